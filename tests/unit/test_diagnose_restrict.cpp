// restrictFit: a session fit's statistics on a subset of its frames (the
// candidates' reference) equal those of a fit of that subset that takes no
// step, which costs every frame's Jacobian. A model with a session block (the
// response), so that its parameters are counted once.
#include <cmath>

#include <gtest/gtest.h>

#include "estimation/diagnose/session_fit.h"
#include "estimation/model/effect.h"
#include "estimation/model/noise_model.h"
#include "estimation/model/pixel_selection.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::diagnose {
namespace {

TEST(RestrictFit, EqualsAFitOfTheSubsetWithoutSteps) {
  testing::HiddenEffects fx;
  fx.gamma = 2.2;
  const auto shots = testing::defaultShots(0);
  const auto s = testing::renderSession(fx, shots, 5);
  ASSERT_EQ(s.frames.size(), shots.size());
  model::ModelCamera cam;
  cam.width = s.width, cam.height = s.height, cam.fx = s.camera.fx, cam.fy = s.camera.fy;
  cam.cx = s.camera.cx, cam.cy = s.camera.cy, cam.markerSizeM = 0.1, cam.markerId = 93;
  auto m = model::ForwardModel::create({"response_curve"});
  ASSERT_TRUE(m.hasValue());
  ASSERT_EQ(m->sessionBlockCount(), 1);
  std::vector<FitFrame> frames;
  std::vector<model::PlateauNoise> plateaus;
  ModelParams start;
  for (size_t i = 0; i < shots.size(); ++i) {
    const auto& sh = shots[i];
    const std::array<double, 6> pose{sh.rvec[0], sh.rvec[1], sh.rvec[2], sh.tvec[0], sh.tvec[1], sh.tvec[2]};
    auto px = model::selectPixels(s.frames[i].image, cam, pose, sh.r + sh.l);
    ASSERT_GT(px.pixels.size(), 500u);
    plateaus.push_back(px.ink), plateaus.push_back(px.paper);
    start.frames.push_back({pose[0], pose[1], pose[2], pose[3], pose[4], pose[5], sh.r, sh.l, sh.theta,
                            px.ink.meanDn, px.paper.meanDn});
    FitFrame f;
    f.index = static_cast<int64_t>(i);
    f.pixels = std::move(px.pixels);
    frames.push_back(std::move(f));
  }
  auto response = model::EffectRegistry::instance().make("response_curve");
  ASSERT_TRUE(response.hasValue());
  start.session.push_back(model::startValues(**response));
  auto noise = model::measureNoise(plateaus);
  ASSERT_TRUE(noise.hasValue());
  assignSigmas(*m, cam, *noise, start, frames);
  FitOptions options;
  options.maxIterations = 3;
  const SessionFit fit = fitSession(*m, cam, frames, start, options);

  const std::vector<size_t> picked{0, 2};
  const SessionFit restricted = restrictFit(*m, frames, fit, picked);
  std::vector<FitFrame> subset;
  for (size_t f : picked) subset.push_back(frames[f]);
  FitOptions none = options;
  none.maxIterations = 0;
  const SessionFit direct = fitSession(*m, cam, subset, restricted.params, none);

  ASSERT_EQ(restricted.params.frames.size(), picked.size());
  for (size_t k = 0; k < picked.size(); ++k) EXPECT_EQ(restricted.params.frames[k], fit.params.frames[picked[k]]);
  EXPECT_EQ(direct.params.frames, restricted.params.frames);  // the direct fit took no step
  EXPECT_EQ(restricted.residualCount, direct.residualCount);
  EXPECT_EQ(restricted.parameterCount, direct.parameterCount);
  EXPECT_EQ(restricted.parameterCount, 2 * m->frameParamCount() + 1);
  EXPECT_NEAR(restricted.chi2, direct.chi2, 1e-9 * direct.chi2);
  EXPECT_NEAR(restricted.logVarSum, direct.logVarSum, 1e-9 * std::abs(direct.logVarSum));
  EXPECT_NEAR(restricted.chi2Dof, direct.chi2Dof, 1e-9 * direct.chi2Dof);
  EXPECT_NEAR(restricted.rmsDn, direct.rmsDn, 1e-9 * direct.rmsDn);
  EXPECT_NEAR(restricted.bic, direct.bic, 1e-9 * std::abs(direct.bic));
  // And the subset's statistics are not the whole fit's.
  EXPECT_LT(restricted.residualCount, fit.residualCount);
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

// FitOptions::warm: a fit that goes on from another takes its first Jacobians
// from that fit's last Gram matrices. The result is the one that evaluating
// them again gives, with one Jacobian a frame fewer; where the sigmas (or the
// model) are others, the Gram matrices are evaluated again. And a fit's
// predictions, taken from its last Jacobian's pass, are the model's at the
// fitted parameters.
#include <cmath>

#include <gtest/gtest.h>

#include "estimation/diagnose/session_fit.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::diagnose {
namespace {

void expectSameFit(const SessionFit& a, const SessionFit& b) {
  EXPECT_EQ(a.params.frames, b.params.frames);
  EXPECT_EQ(a.params.session, b.params.session);
  EXPECT_EQ(a.chi2, b.chi2);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.sigmas.frames, b.sigmas.frames);
  EXPECT_EQ(a.sigmas.session, b.sigmas.session);
}

TEST(WarmFit, GoesOnFromTheLastJacobians) {
  testing::HiddenEffects fx;
  fx.gamma = 2.2;
  const auto shots = testing::defaultShots(1);
  const auto s = testing::renderSession(fx, shots, 11);
  auto m = model::ForwardModel::create({"response_curve"});
  ASSERT_TRUE(m.hasValue());
  auto setup = testing::fitSetup(s, shots, *m);
  const auto& frames = setup.frames;
  ASSERT_EQ(frames.size(), shots.size());
  const int64_t n = static_cast<int64_t>(frames.size());

  FitOptions options;
  options.maxIterations = 2;
  const SessionFit first = fitSession(*m, setup.cam, frames, setup.start, options);
  ASSERT_EQ(first.grams.size(), frames.size());
  EXPECT_GT(first.frameJacobians, n);

  // The joint fit and the frames' own fits (session held), each cold and warm.
  for (bool hold : {false, true}) {
    SCOPED_TRACE(hold ? "session held" : "joint");
    FitOptions on;
    on.maxIterations = 3;
    on.holdSession = hold;
    const SessionFit cold = fitSession(*m, setup.cam, frames, first.params, on);
    on.warm = &first.grams;
    const SessionFit warm = fitSession(*m, setup.cam, frames, first.params, on);
    expectSameFit(warm, cold);
    EXPECT_EQ(warm.frameJacobians, cold.frameJacobians - n);
  }

  FitOptions on;
  on.maxIterations = 3;
  on.warm = &first.grams;
  {
    SCOPED_TRACE("other sigmas");
    auto rescaled = frames;
    for (auto& f : rescaled)
      for (auto& px : f.pixels) px.sigma *= 1.25;
    FitOptions cold = on;
    cold.warm = nullptr;
    const SessionFit a = fitSession(*m, setup.cam, rescaled, first.params, cold);
    const SessionFit b = fitSession(*m, setup.cam, rescaled, first.params, on);
    expectSameFit(b, a);
    EXPECT_EQ(b.frameJacobians, a.frameJacobians);
  }
  {
    SCOPED_TRACE("another model");
    auto other = model::ForwardModel::create({"response_curve"});
    ASSERT_TRUE(other.hasValue());
    FitOptions cold = on;
    cold.warm = nullptr;
    const SessionFit a = fitSession(*other, setup.cam, frames, first.params, cold);
    const SessionFit b = fitSession(*other, setup.cam, frames, first.params, on);
    EXPECT_EQ(b.frameJacobians, a.frameJacobians);
  }
  {
    SCOPED_TRACE("another start");
    ModelParams moved = first.params;
    moved.frames[0][7] += 0.05;  // l of the first frame
    FitOptions cold = on;
    cold.warm = nullptr;
    const SessionFit a = fitSession(*m, setup.cam, frames, moved, cold);
    const SessionFit b = fitSession(*m, setup.cam, frames, moved, on);
    expectSameFit(b, a);
    EXPECT_EQ(b.frameJacobians, a.frameJacobians - (n - 1));  // every frame but the first
  }
}

// The fit's predictions and residuals, taken from its last Jacobian's pass,
// are the model's predictions at the fitted parameters.
TEST(WarmFit, StatisticsAreThoseOfTheFittedParameters) {
  testing::HiddenEffects fx;
  fx.vignetting = std::array<double, 2>{-0.2, 0.05};
  const auto shots = testing::defaultShots(2);
  const auto s = testing::renderSession(fx, shots, 12);
  auto m = model::ForwardModel::create({"vignetting"});
  ASSERT_TRUE(m.hasValue());
  auto setup = testing::fitSetup(s, shots, *m);
  for (bool hold : {false, true}) {
    FitOptions options;
    options.maxIterations = 3;
    options.holdSession = hold;
    const SessionFit fit = fitSession(*m, setup.cam, setup.frames, setup.start, options);
    ASSERT_EQ(fit.predictedDn.size(), setup.frames.size());
    double chi2 = 0;
    for (size_t f = 0; f < setup.frames.size(); ++f) {
      const auto pred = predictFrame(*m, setup.cam, setup.frames[f], fit.params, f);
      ASSERT_EQ(fit.predictedDn[f].size(), pred.size());
      for (size_t i = 0; i < pred.size(); ++i) {
        const auto& px = setup.frames[f].pixels[i];
        EXPECT_NEAR(fit.predictedDn[f][i], pred[i], 1e-9 * 255) << "frame " << f << " pixel " << i;
        EXPECT_EQ(fit.residualsDn[f][i], px.value - fit.predictedDn[f][i]);
        chi2 += std::pow((px.value - pred[i]) / px.sigma, 2);
      }
    }
    EXPECT_NEAR(fit.chi2, chi2, 1e-9 * chi2);
  }
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

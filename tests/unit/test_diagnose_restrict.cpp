// restrictFit: a session fit's statistics on a subset of its frames (the
// candidates' reference) equal those of a fit of that subset that takes no
// step, which costs every frame's Jacobian. A model with a session block (the
// response), so that its parameters are counted once.
#include <cmath>

#include <gtest/gtest.h>

#include "estimation/diagnose/session_fit.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::diagnose {
namespace {

TEST(RestrictFit, EqualsAFitOfTheSubsetWithoutSteps) {
  testing::HiddenEffects fx;
  fx.gamma = 2.2;
  const auto shots = testing::defaultShots(0);
  const auto s = testing::renderSession(fx, shots, 5);
  ASSERT_EQ(s.frames.size(), shots.size());
  auto m = model::ForwardModel::create({"response_curve"});
  ASSERT_TRUE(m.hasValue());
  ASSERT_EQ(m->sessionBlockCount(), 1);
  auto setup = testing::fitSetup(s, shots, *m);
  const auto& cam = setup.cam;
  const auto& frames = setup.frames;
  const ModelParams& start = setup.start;
  ASSERT_EQ(frames.size(), shots.size());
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

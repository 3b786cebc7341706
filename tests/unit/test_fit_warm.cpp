// FitOptions::warm: a fit that goes on from another takes its first Jacobians
// from that fit's last Gram matrices. The result is the one that evaluating
// them again gives, with one Jacobian a frame fewer; where the sigmas (or the
// model) are others, the Gram matrices are evaluated again.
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

}  // namespace
}  // namespace blurmatch::estimation::diagnose

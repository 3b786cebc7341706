// A few sessions of bench/bench_sweep (docs/diagnose.md, "Power, measured") run
// through the same code as the bench: hw_sim renders a camera with hidden effects
// drawn from the bench's seed, the loop goes as its verdicts direct, and the
// estimate with the saved model is compared with hw_sim's truth.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "bench/bench_sweep.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace sweep = bench::sweep;

sweep::Runner runner() {
  return [](const std::vector<std::string>& args) {
    const test::CommandResult r = test::runBlurmatch(args);
    return sweep::RunResult{r.exitCode, r.out, r.err};
  };
}

TEST(BenchSweep, SessionsAreDrawnFromTheSeedAlone) {
  const auto a = sweep::drawSession(3434, 5), b = sweep::drawSession(3434, 5), c = sweep::drawSession(3434, 6);
  EXPECT_EQ(a.yaml, b.yaml);
  EXPECT_NE(a.yaml, c.yaml);
  for (int i = 0; i < 60; ++i) {
    const auto s = sweep::drawSession(3434, i);
    ASSERT_GE(s.effects.size(), 1u);
    ASSERT_LE(s.effects.size(), 2u);
    if (s.effects.size() == 2) EXPECT_NE(s.effects[0].kind, s.effects[1].kind);
    EXPECT_GE(s.frames, 8);
    EXPECT_LE(s.frames, 12);
  }
}

// The bench's sessions 23 and 58 (9 and 10 frames): a vignetting of k1 -0.335
// centred at (252, 137), a response curve of gamma 1.27; each named in the first
// step, nothing false, the model within the noise's bound, the estimate back to
// the clean camera's accuracy, the fitted parameters near the hidden ones.
TEST(BenchSweep, TheLoopNamesTheHiddenEffectsAndTheEstimateComesBack) {
  test::TempDir tmp("blurmatch-sweep");
  std::vector<sweep::SessionResult> all;
  for (int index : {23, 58}) {
    const auto spec = sweep::drawSession(3434, index);
    const auto r = sweep::runSession(spec, tmp / ("s" + std::to_string(index)), runner(), 2);
    ASSERT_TRUE(r.error.empty()) << r.error;
    std::string hidden;
    for (const auto& h : spec.effects) hidden += h.kind + " " + h.label + "; ";
    SCOPED_TRACE("session " + std::to_string(index) + ": " + hidden);
    EXPECT_TRUE(r.missed.empty()) << "missed " << sweep::joinNames(r.missed);
    EXPECT_TRUE(r.falseNamed.empty()) << "falsely named " << sweep::joinNames(r.falseNamed);
    ASSERT_FALSE(r.steps.empty());
    EXPECT_FALSE(r.steps.back().missing) << "the last step names nothing more";
    EXPECT_FALSE(r.unexplainedAfter) << r.chi2DofAfter << " against " << r.boundAfter;
    EXPECT_LE(r.chi2DofAfter, r.boundAfter);
    EXPECT_GE(r.okFrames, spec.frames - 2);
    EXPECT_LE(r.medR, 0.05);
    EXPECT_LE(r.medL, 0.08);
    // Every fitted session parameter against its hidden value, within 4 of its sigmas.
    ASSERT_FALSE(r.z.empty());
    for (const auto& z : r.z) {
      EXPECT_GT(z.sigma, 0) << z.param;
      EXPECT_LT(std::abs(z.z), 4.0) << z.param << " " << z.fitted << " +- " << z.sigma << " (true " << z.truth << ")";
    }
    all.push_back(r);
  }
  const std::string t = sweep::tables(all);
  EXPECT_NE(t.find("### Per effect"), std::string::npos) << t;
  EXPECT_NE(t.find("False effects named: none."), std::string::npos) << t;
}

// The bench's session 20 (8 frames): a defocus_gradient alone, the focus at
// 0.31 m in front of a marker at 0.55 to 0.8 m (strong), which the verdict once
// left unnamed: its refit is decisive (delta BIC about -1100) but lowered
// chi2/dof by 0.015 from a model already within the noise's bound, under a flat
// 0.02. Named in the first step now, and nothing after it; its focus fitted
// near the hidden one.
TEST(BenchSweep, ALoneDefocusGradientIsNamed) {
  test::TempDir tmp("blurmatch-sweep-g");
  const auto spec = sweep::drawSession(3434, 20);
  ASSERT_EQ(spec.effects.size(), 1u);
  ASSERT_EQ(spec.effects[0].kind, "defocus_gradient");
  const auto r = sweep::runSession(spec, tmp / "s20", runner(), 2);
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.steps.empty());
  ASSERT_TRUE(r.steps.front().missing) << "the first step names nothing";
  EXPECT_EQ(*r.steps.front().missing, "defocus_gradient");
  EXPECT_EQ(r.named, std::vector<std::string>{"defocus_gradient"});
  EXPECT_TRUE(r.falseNamed.empty()) << sweep::joinNames(r.falseNamed);
  EXPECT_TRUE(r.missed.empty()) << sweep::joinNames(r.missed);
  EXPECT_FALSE(r.steps.back().missing) << "the last step names nothing more";
  EXPECT_LE(r.chi2DofAfter, r.boundAfter);
  bool focus = false;
  for (const auto& z : r.z) {
    if (z.param != "defocus_gradient.focus_m") continue;
    focus = true;
    EXPECT_NEAR(z.fitted, z.truth, 0.02) << z.fitted << " +- " << z.sigma;
  }
  EXPECT_TRUE(focus) << "no defocus_gradient.focus_m in the last step's fit";
}

// The bench's session 21 (9 frames): hw_sim's sensor_crosstalk at 0.128, outside
// the vocabulary: no effect is named, and the loop ends "unexplained".
TEST(BenchSweep, AnEffectOutsideTheVocabularyIsLeftUnexplainedNotNamed) {
  test::TempDir tmp("blurmatch-sweep-x");
  const auto spec = sweep::drawSession(3434, 21);
  ASSERT_EQ(spec.effects.size(), 1u);
  ASSERT_EQ(spec.effects[0].kind, "sensor_crosstalk");
  const auto r = sweep::runSession(spec, tmp / "s21", runner(), 2);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_TRUE(r.named.empty()) << sweep::joinNames(r.named);
  EXPECT_TRUE(r.falseNamed.empty()) << sweep::joinNames(r.falseNamed);
  EXPECT_TRUE(r.unexplainedAfter) << r.chi2DofAfter << " against " << r.boundAfter;
  EXPECT_GT(r.chi2DofAfter, r.boundAfter);
  EXPECT_TRUE(sweep::namedAll(r));
}

}  // namespace
}  // namespace blurmatch

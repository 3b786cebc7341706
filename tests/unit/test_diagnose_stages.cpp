// The diagnosis' verdict stage alone (estimation/diagnose/stages.h), on
// candidates made up to sit on each side of the rules of diagnose.h: the stage
// needs no images, no fit and no session.
#include <cmath>

#include <gtest/gtest.h>

#include "estimation/diagnose/stages.h"

namespace blurmatch::estimation::diagnose {
namespace {

SessionFit fitWith(double chi2Dof, int64_t residuals = 100000) {
  SessionFit f;
  f.residualCount = residuals;
  f.parameterCount = 100;
  f.chi2Dof = chi2Dof;
  f.chi2 = chi2Dof * static_cast<double>(residuals - 100);
  return f;
}

CandidateResult candidate(const std::string& name, double deltaBic, double removed, double after) {
  CandidateResult c;
  c.effect = name;
  c.deltaBic = deltaBic;
  c.excessRemoved = removed;
  c.chi2DofAfter = after;
  return c;
}

CandidatesStage stageOf(std::vector<CandidateResult> c, double baseChi2Dof, int frames = 8) {
  CandidatesStage s;
  s.candidates = std::move(c);
  s.frames = frames;
  s.baseChi2Dof = baseChi2Dof;
  s.baseDof = 99900;
  return s;
}

TEST(VerdictStage, NamesTheBestCandidateThatPassesEveryRuleAndAddsItsRung) {
  std::vector<LadderStep> ladder{{"base", {"defocus"}, 2.0, 3.0}};
  const auto c = stageOf({candidate("vignetting", -5000, 0.95, 1.01), candidate("gaussian_blur", -400, 0.2, 1.8)}, 2.0);
  const Verdict v = verdictStage(fitWith(2.0), c, 8, {"defocus"}, ladder);
  ASSERT_TRUE(v.missingEffect);
  EXPECT_EQ(*v.missingEffect, "vignetting");
  EXPECT_FALSE(v.unexplained);
  ASSERT_EQ(ladder.size(), 2u);
  EXPECT_EQ(ladder[1].label, "+vignetting (verdict)");
  EXPECT_EQ(ladder[1].model, (std::vector<std::string>{"defocus", "vignetting"}));
  EXPECT_DOUBLE_EQ(ladder[1].chi2Dof, 1.01);
}

TEST(VerdictStage, ACandidateThatRemovesTooLittleIsNotNamedAndTheRestIsUnexplained) {
  std::vector<LadderStep> ladder;
  // Strong evidence (delta BIC) but under half the excess removed.
  const auto c = stageOf({candidate("gaussian_blur", -900, 0.3, 1.7)}, 2.0);
  const Verdict v = verdictStage(fitWith(2.0), c, 8, {"defocus"}, ladder);
  EXPECT_FALSE(v.missingEffect);
  EXPECT_TRUE(v.unexplained);
  EXPECT_NE(v.reason.find("no candidate passes"), std::string::npos) << v.reason;
  EXPECT_NE(v.reason.find("unexplained"), std::string::npos) << v.reason;
  EXPECT_TRUE(ladder.empty());
}

TEST(VerdictStage, WeakEvidenceOrATinyDropIsNotNamed) {
  std::vector<LadderStep> ladder;
  for (const auto& k : {candidate("a", -5, 0.9, 1.0), candidate("b", -50, 0.9, 1.035)}) {
    const Verdict v = verdictStage(fitWith(1.04), stageOf({k}, 1.04), 8, {}, ladder);
    EXPECT_FALSE(v.missingEffect) << k.effect;
  }
}

// The drop a candidate must make is the model's own approximation error
// (kModelFloorChi2Dof), and the share of the excess it must remove is of the
// excess beyond that floor. bench_sweep's session 22 (a defocus_gradient
// alone): delta BIC -981, chi2/dof 1.0315 -> 1.0201, 36 % of chi2 - dof
// removed, 53 % of what lies beyond 1 + floor: named. Under the flat 0.02 drop
// and 50 % of chi2 - dof it was not.
TEST(VerdictStage, ADecisiveCandidateThatRemovesMostOfTheExcessBeyondTheFloorIsNamed) {
  std::vector<LadderStep> ladder;
  const double base = 1.0315, after = 1.0201, removed = (base - after) / (base - 1.0);
  const auto k = candidate("defocus_gradient", -981, removed, after);
  EXPECT_NEAR(excessBeyondFloorRemoved(k, base), (base - after) / (base - 1.0 - kModelFloorChi2Dof), 1e-12);
  const Verdict v = verdictStage(fitWith(base), stageOf({k}, base), 8, {}, ladder);
  ASSERT_TRUE(v.missingEffect) << v.reason;
  EXPECT_EQ(*v.missingEffect, "defocus_gradient");
  EXPECT_FALSE(v.unexplained) << v.reason;
  EXPECT_NE(v.reason.find("% of the excess beyond the model floor 0.01"), std::string::npos) << v.reason;
}

// What the rules keep out: a decisive candidate that lowers chi2/dof by less
// than the model floor (all it could gain from the approximation error of a
// complete model), and one that removes under half of an excess well above the
// floor (an effect outside the vocabulary that a candidate only partly mimics:
// crosstalk beside a Gaussian).
TEST(VerdictStage, ADropWithinTheFloorOrHalfAnExcessBeyondItIsNotNamed) {
  std::vector<LadderStep> ladder;
  // Complete model at 1.02: a candidate absorbing 0.009 of it.
  auto soak = candidate("gaussian_blur", -1500, 0.009 / 0.02, 1.011);
  Verdict v = verdictStage(fitWith(1.02), stageOf({soak}, 1.02), 8, {}, ladder);
  EXPECT_FALSE(v.missingEffect) << v.reason;
  EXPECT_NE(v.reason.find("drop in chi2/dof >= 0.01"), std::string::npos) << v.reason;
  // Crosstalk-like: chi2/dof 1.12 -> 1.07, 42 % of chi2 - dof, 45 % beyond the floor.
  auto part = candidate("gaussian_blur", -8000, 0.05 / 0.12, 1.07);
  EXPECT_LT(excessBeyondFloorRemoved(part, 1.12), kVerdictExcessFraction);
  v = verdictStage(fitWith(1.12), stageOf({part}, 1.12), 8, {}, ladder);
  EXPECT_FALSE(v.missingEffect) << v.reason;
  EXPECT_TRUE(v.unexplained) << v.reason;
  // Within the floor there is no excess beyond it: what a candidate removes is all of it, none is none.
  EXPECT_DOUBLE_EQ(excessBeyondFloorRemoved(candidate("a", -20, 0.3, 1.0), 1.008), 1.0);
  EXPECT_DOUBLE_EQ(excessBeyondFloorRemoved(candidate("a", -20, 0.0, 1.0), 1.008), 0.0);
  EXPECT_TRUE(ladder.empty());
}

TEST(VerdictStage, AModelAtTheNoiseFloorIsNeitherMissingNorUnexplained) {
  std::vector<LadderStep> ladder;
  const Verdict v = verdictStage(fitWith(1.01), stageOf({}, 1.01), 8, {}, ladder);
  EXPECT_FALSE(v.missingEffect);
  EXPECT_FALSE(v.unexplained);
}

// "None" means none: the bound is the spread of a chi2 with that many degrees
// of freedom above the model's floor, and the reason states it. The trial's
// case: chi2/dof 1.044 was "none" under a flat 1.05.
TEST(VerdictStage, NothingIsMissingOnlyWithinWhatTheNoiseExplainsForThatManyPixels) {
  EXPECT_DOUBLE_EQ(noiseBoundChi2Dof(20000), 1.0 + kModelFloorChi2Dof + kNoiseBoundSigmas * std::sqrt(2.0 / 20000));
  EXPECT_GT(noiseBoundChi2Dof(2000), noiseBoundChi2Dof(200000));
  std::vector<LadderStep> ladder;
  const auto weak = candidate("gaussian_blur", -40, 0.2, 1.035);
  Verdict v = verdictStage(fitWith(1.044, 100000), stageOf({weak}, 1.044), 8, {}, ladder);
  EXPECT_FALSE(v.missingEffect);
  EXPECT_TRUE(v.unexplained) << v.reason;
  EXPECT_NEAR(v.boundChi2Dof, noiseBoundChi2Dof(99900), 1e-12);
  EXPECT_NE(v.reason.find("residuals remain unexplained: chi2/dof 1.044 is above what the noise explains, "),
            std::string::npos)
      << v.reason;
  EXPECT_NE(v.reason.find("for 99900 degrees of freedom (1 + 0.01 model floor + 3 sqrt(2 / dof))"), std::string::npos)
      << v.reason;
  StructureScores scores;
  scores.horizontalAsymmetry = 6.5;
  v = verdictStage(fitWith(1.044, 100000), stageOf({weak}, 1.044), 8, {}, ladder, &scores);
  EXPECT_NE(v.reason.find("structure scores (about 0..3 for a complete model): horizontal_asymmetry 6.5"),
            std::string::npos)
      << v.reason;
  // The same chi2/dof over a few thousand pixels is within the noise's spread.
  v = verdictStage(fitWith(1.044, 3000), stageOf({weak}, 1.044), 8, {}, ladder);
  EXPECT_FALSE(v.unexplained) << v.reason;
  EXPECT_NE(v.reason.find("nothing is missing: chi2/dof 1.044 is within what the noise explains"), std::string::npos)
      << v.reason;
}

TEST(VerdictStage, OnASubsetOfFramesTheReasonAndTheRungSaySo) {
  std::vector<LadderStep> ladder;
  const auto c = stageOf({candidate("response_curve", -1e5, 0.99, 1.0)}, 20.0, 12);
  const Verdict v = verdictStage(fitWith(20.0), c, 100, {}, ladder);
  ASSERT_TRUE(v.missingEffect);
  EXPECT_NE(v.reason.find("(on 12 of 100 frames)"), std::string::npos) << v.reason;
  ASSERT_EQ(ladder.size(), 1u);
  EXPECT_EQ(ladder[0].label, "+response_curve (verdict, 12 frames)");
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

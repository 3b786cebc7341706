// The diagnosis on hw_sim sessions with one hidden effect (fixed seeds, several
// parameter values and poses per effect): each vocabulary effect is named, a
// session with none gets no verdict, the effect outside the vocabulary
// (hw_sim's sensor_crosstalk) is reported unexplained, and with the named
// effect added chi2/dof is at most 1.1.
#include <algorithm>
#include <iostream>
#include <tuple>

#include "tests/support/diagnose_support.h"

namespace blurmatch::estimation::diagnose {
namespace {

using testing::HiddenEffects;

DiagnoseResult run(const HiddenEffects& fx, int variant, uint64_t seed, std::vector<std::string> added = {}) {
  const auto s = testing::renderSession(fx, testing::defaultShots(variant), seed);
  DiagnoseOptions opt;
  opt.addedEffects = std::move(added);
  std::vector<std::tuple<std::string, int, int>> steps;
  opt.progress = [&](const std::string& step, int done, int total) { steps.emplace_back(step, done, total); };
  auto r = diagnoseSession(s, opt);
  EXPECT_TRUE(r.hasValue()) << r.status().toString();
  if (!r) return {};
  // Progress: every frame estimated, then the fit, then each candidate once, in order.
  size_t estimating = 0, candidates = 0;
  for (const auto& [step, done, total] : steps) {
    if (step == "estimating frames") {
      EXPECT_EQ(done, static_cast<int>(estimating++));
      EXPECT_EQ(total, static_cast<int>(s.frames.size()));
    } else if (step.rfind("candidate ", 0) == 0) {
      EXPECT_EQ(done, static_cast<int>(candidates++));
      const std::string effect = step.substr(10);
      EXPECT_TRUE(std::any_of(r->candidates.begin(), r->candidates.end(),
                              [&](const CandidateResult& c) { return c.effect == effect; }))
          << effect;
    }
  }
  EXPECT_EQ(estimating, s.frames.size());
  EXPECT_EQ(candidates, r->candidates.size());
  std::cout << "model chi2/dof " << r->fit.chi2Dof << " noise read " << r->noise.readDn << " shot "
            << r->noise.shotDn2PerDn << " verdict " << (r->verdict.missingEffect ? *r->verdict.missingEffect : "none")
            << (r->verdict.unexplained ? " unexplained" : "") << "\n";
  for (const auto& c : r->candidates)
    std::cout << "  " << c.effect << " dBIC " << c.deltaBic << " chi2/dof " << c.chi2DofAfter << " removed "
              << c.excessRemoved << "\n";
  return *r;
}

TEST(DiagnoseHidden, NoHiddenEffectGetsNoVerdict) {
  for (int variant : {0, 1}) {
    const DiagnoseResult r = run({}, variant, 100 + variant);
    EXPECT_FALSE(r.verdict.missingEffect.has_value()) << *r.verdict.missingEffect;
    EXPECT_FALSE(r.verdict.unexplained);
    EXPECT_LT(r.fit.chi2Dof, 1.1);
  }
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

namespace blurmatch::estimation::diagnose {
namespace {

struct Case {
  std::string effect;
  HiddenEffects fx;
  int variant;
};

class HiddenEffect : public ::testing::TestWithParam<Case> {};

TEST_P(HiddenEffect, IsNamedAndAddingItCompletesTheModel) {
  const Case& c = GetParam();
  const DiagnoseResult r = run(c.fx, c.variant, 500 + c.variant);
  ASSERT_TRUE(r.verdict.missingEffect.has_value()) << r.verdict.reason;
  EXPECT_EQ(*r.verdict.missingEffect, c.effect) << r.verdict.reason;
  ASSERT_FALSE(r.candidates.empty());
  EXPECT_EQ(r.candidates.front().effect, c.effect);
  EXPECT_LE(r.candidates.front().chi2DofAfter, 1.1);
  // The named candidate was refit on after the screen (to convergence or the cap); every other one
  // converged, was screened, or (its screened delta BIC already very strong) was refit on as well.
  EXPECT_FALSE(r.candidates.front().screened) << r.candidates.front().iterations << " iterations";
  for (const auto& c : r.candidates)
    EXPECT_TRUE(c.converged || c.screened || &c == &r.candidates.front() || c.deltaBic < -10.0) << c.effect;
  EXPECT_FALSE(r.verdict.unexplained) << r.verdict.reason;
}

HiddenEffects gammaFx(double g) { HiddenEffects f; f.gamma = g; return f; }
HiddenEffects vignFx(double k1, double k2) { HiddenEffects f; f.vignetting = std::array<double, 2>{k1, k2}; return f; }
HiddenEffects focusFx(double m) { HiddenEffects f; f.focusM = m; return f; }
HiddenEffects gaussFx(double s) { HiddenEffects f; f.sigmaPx = s; return f; }
HiddenEffects distFx(double k1, double k2) { HiddenEffects f; f.distortion = std::array<double, 5>{k1, k2, 0, 0, 0}; return f; }

INSTANTIATE_TEST_SUITE_P(
    Vocabulary, HiddenEffect,
    ::testing::Values(Case{"response_curve", gammaFx(2.2), 0}, Case{"response_curve", gammaFx(1.6), 1},
                      Case{"vignetting", vignFx(-0.4, 0.0), 2}, Case{"vignetting", vignFx(-0.25, -0.1), 3},
                      Case{"defocus_gradient", focusFx(0.35), 0}, Case{"defocus_gradient", focusFx(0.8), 1},
                      Case{"gaussian_blur", gaussFx(1.0), 2}, Case{"gaussian_blur", gaussFx(0.6), 3},
                      Case{"lens_distortion", distFx(-0.35, 0.1), 0}, Case{"lens_distortion", distFx(0.25, 0.0), 1}),
    [](const ::testing::TestParamInfo<Case>& info) { return info.param.effect + "_" + std::to_string(info.index); });

TEST(DiagnoseHidden, CrosstalkOutsideTheVocabularyIsUnexplained) {
  HiddenEffects fx;
  fx.crosstalk = 0.3;
  const DiagnoseResult r = run(fx, 0, 900);
  EXPECT_TRUE(r.verdict.unexplained) << r.verdict.reason;
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

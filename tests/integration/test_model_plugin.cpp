// A user's own effect through the plugin interface (estimation/model/effect.h):
// hw_sim's `sensor_crosstalk`, which the vocabulary lacks. Without it the
// diagnosis calls the residuals unexplained; with it added the error falls.
// docs/tutorial-add-an-effect.md walks through this file and quotes its output.
#include <iostream>

#include "estimation/model/effect.h"
#include "tests/support/diagnose_support.h"

namespace blurmatch::tutorial {
namespace {

using estimation::model::EffectBase;
using estimation::model::Tap;

// A fraction of each pixel's charge moves to its right-hand neighbour:
// out(u) = (1 - f) in(u) + f in(u - 1), in the linear signal after vignetting.
class SensorCrosstalk : public EffectBase<SensorCrosstalk> {
 public:
  std::string name() const override { return "sensor_crosstalk"; }
  // Its description: a session-wide fraction between 0 and 0.5, neutral at 0,
  // fitted from 0.05 (the registry adds it to the vocabulary).
  blurmatch::vocab::EffectSpec spec() const override {
    blurmatch::vocab::EffectSpec e;
    e.name = name();
    e.cause = "charge leaking to the right-hand neighbour pixel";
    e.does = "charge leak to the right neighbour, fraction f";
    e.scope = blurmatch::vocab::Scope::kSession;
    blurmatch::vocab::Param f;
    f.name = f.json = "fraction";
    f.lower = 0.0, f.upper = 0.5, f.neutral = 0.0, f.step = 1e-5, f.start = 0.05;
    e.params = {f};
    return e;
  }
  // p[0] = fraction (0..0.5)
  template <typename T>
  bool tapsT(const T* p, std::vector<Tap<T>>& out) const {
    out.push_back({0, 0, T(1.0) - p[0]});
    out.push_back({-1, 0, p[0]});
    return true;
  }
};

BLURMATCH_REGISTER_EFFECT(SensorCrosstalk)

TEST(Plugin, CrosstalkIsUnexplainedUntilTheUsersEffectIsAdded) {
  testing::HiddenEffects fx;
  fx.crosstalk = 0.3;
  const auto session = testing::renderSession(fx, testing::defaultShots(1), 4100);
  estimation::diagnose::DiagnoseOptions opt;
  // The vocabulary's candidates only (the plugin is registered in this test
  // binary: leave it out here to see what the vocabulary alone says).
  opt.skipCandidates = {"sensor_crosstalk"};
  auto before = estimation::diagnose::diagnoseSession(session, opt);
  ASSERT_TRUE(before.hasValue()) << before.status().toString();
  std::cout << "without: chi2/dof " << before->fit.chi2Dof << ", rms " << before->fit.rmsDn << " DN\n";
  for (const auto& c : before->candidates)
    std::cout << "  candidate " << c.effect << ": delta BIC " << c.deltaBic << ", chi2/dof after " << c.chi2DofAfter
              << ", removes " << 100 * c.excessRemoved << " %\n";
  std::cout << "  verdict: " << before->verdict.reason << "\n";
  EXPECT_TRUE(before->verdict.unexplained) << before->verdict.reason;
  EXPECT_FALSE(before->verdict.missingEffect.has_value());

  opt.addedEffects = {"sensor_crosstalk"};
  opt.candidates = false;
  auto after = estimation::diagnose::diagnoseSession(session, opt);
  ASSERT_TRUE(after.hasValue()) << after.status().toString();
  for (const auto& s : after->ladder) std::cout << "ladder " << s.label << ": chi2/dof " << s.chi2Dof << "\n";
  const auto& p = after->params.back();
  ASSERT_EQ(p.first, "sensor_crosstalk");
  std::cout << "fraction " << std::get<1>(p.second[0]) << " +- " << std::get<2>(p.second[0]) << "\n";
  EXPECT_NEAR(std::get<1>(p.second[0]), 0.3, 0.05);
  EXPECT_LE(after->fit.chi2Dof, 1.1);
  EXPECT_LT(after->fit.chi2Dof, before->fit.chi2Dof);
  EXPECT_FALSE(after->verdict.unexplained);
}

}  // namespace
}  // namespace blurmatch::tutorial

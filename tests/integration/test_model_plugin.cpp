// A user's own effect through the plugin interface (estimation/model/effect.h):
// hw_sim's `sensor_crosstalk`, which the vocabulary lacks. Without it the
// diagnosis calls the residuals unexplained; with it added the error falls.
// docs/tutorial-add-an-effect.md walks through this file and quotes its output.
#include <iostream>

#include "tests/support/diagnose_support.h"

// The user's effect itself, the file a plugin is built from; compiled into this
// test, where its registration function is called directly instead of by
// --plugin's loader (test_plugin_out_of_tree.cpp builds it as a plugin).
#include "examples/sensor_crosstalk_plugin/sensor_crosstalk.cpp"

namespace blurmatch::tutorial {
namespace {

const bool kRegistered = blurmatch_plugin_register();

TEST(Plugin, CrosstalkIsUnexplainedUntilTheUsersEffectIsAdded) {
  ASSERT_TRUE(kRegistered);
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

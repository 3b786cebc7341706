// `blurmatch config show|check`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "config/config.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using ::testing::HasSubstr;
using test::runBlurmatch;

TEST(ConfigCli, ShowPrintsTheDefaultsAsLoadableYaml) {
  for (const char* kind : {"rig", "camera", "model"}) {
    auto r = runBlurmatch({"config", "show", kind});
    ASSERT_EQ(r.exitCode, 0) << kind << ": " << r.err;
    EXPECT_TRUE(r.err.empty()) << r.err;
    if (std::string(kind) == "rig") {
      auto rig = loadRigConfigFromString(r.out, "show");
      ASSERT_TRUE(rig) << rig.status().toString();
      EXPECT_EQ(*rig, defaultRigConfig());
    } else if (std::string(kind) == "camera") {
      auto camera = loadCameraConfigFromString(r.out, "show");
      ASSERT_TRUE(camera) << camera.status().toString();
      EXPECT_EQ(*camera, defaultCameraConfig());
    } else {
      auto model = loadModelConfigFromString(r.out, "show");
      ASSERT_TRUE(model) << model.status().toString();
      EXPECT_EQ(*model, defaultModelConfig());
    }
  }
}

TEST(ConfigCli, ShowMergesAFileAndAppliesAdjustments) {
  test::TempDir dir;
  test::writeText(dir / "my_rig.yaml", "marker:\n  id: 93\ntrigger:\n  pulse_width_us: 2000000\n");
  auto r = runBlurmatch({"config", "show", "rig", (dir / "my_rig.yaml").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("  id: 93\n"));
  EXPECT_THAT(r.out, HasSubstr("  pulse_width_us: 16667\n"));
  EXPECT_THAT(r.err, HasSubstr("rig.trigger.pulse_width_us: 2000000 us exceeds the trigger period"));
  auto lone = runBlurmatch({"config", "show", (dir / "my_rig.yaml").string()});
  EXPECT_EQ(lone.exitCode, 0) << lone.err;
  EXPECT_EQ(lone.out, r.out);
}

TEST(ConfigCli, CheckExitCodes) {
  test::TempDir dir;
  test::writeText(dir / "ok.yaml", "marker:\n  id: 3\n");
  test::writeText(dir / "adjusted.yaml", "trigger:\n  rate_hz: 30\n  pulse_width_us: 2000000\n");
  test::writeText(dir / "invalid.yaml", "camera:\n  exposure_us: -5\n");
  test::writeText(dir / "typo.yaml", "trigger:\n  backend: sim\n  lien: 4\n");
  test::writeText(dir / "camera.yaml", "exposure_us: 100\n");

  auto ok = runBlurmatch({"config", "check", (dir / "ok.yaml").string()});
  EXPECT_EQ(ok.exitCode, 0) << ok.err;
  EXPECT_THAT(ok.out, HasSubstr("valid"));

  auto adjusted = runBlurmatch({"config", "check", (dir / "adjusted.yaml").string()});
  EXPECT_EQ(adjusted.exitCode, 0) << adjusted.err;
  EXPECT_THAT(adjusted.out, HasSubstr("adjusted"));
  EXPECT_THAT(adjusted.err, HasSubstr("line 3: rig.trigger.pulse_width_us"));
  EXPECT_THAT(adjusted.err, HasSubstr("using 16667 us"));

  auto invalid = runBlurmatch({"config", "check", (dir / "invalid.yaml").string()});
  EXPECT_EQ(invalid.exitCode, 2);
  EXPECT_THAT(invalid.err, HasSubstr("invalid.yaml line 2: rig.camera.exposure_us: -5 is out of range [1, 10000000]"));

  auto typo = runBlurmatch({"config", "check", (dir / "typo.yaml").string()});
  EXPECT_EQ(typo.exitCode, 2);
  EXPECT_THAT(typo.err, HasSubstr("typo.yaml line 3: unknown key trigger.lien (did you mean line?)"));

  // The kind comes from the file's name, or --kind.
  auto camera = runBlurmatch({"config", "check", (dir / "camera.yaml").string()});
  EXPECT_EQ(camera.exitCode, 0) << camera.err;
  auto asModel = runBlurmatch({"config", "check", (dir / "camera.yaml").string(), "--kind", "model"});
  EXPECT_EQ(asModel.exitCode, 2);
  EXPECT_THAT(asModel.err, HasSubstr("unknown key exposure_us"));

  auto missing = runBlurmatch({"config", "check", (dir / "nope.yaml").string()});
  EXPECT_EQ(missing.exitCode, 2);
  EXPECT_THAT(missing.err, HasSubstr("nope.yaml"));
}

}  // namespace
}  // namespace blurmatch

namespace blurmatch {
namespace {

// The rig template's simulated trigger with a real camera's ID: valid, but said.
TEST(ConfigCli, CheckWarnsOfASimulatedTriggerWithARealCamera) {
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", "camera:\n  device_id: Basler-acA1300-12345\n  trigger: {mode: on}\n"
                                    "trigger: {backend: sim}\n");
  auto r = test::runBlurmatch({"config", "check", (dir / "rig.yaml").string()});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("warning: " + (dir / "rig.yaml").string() +
                       " line 4: rig.trigger.backend: sim fires only blurmatch's simulated camera"),
            std::string::npos)
      << r.err;
  test::writeText(dir / "sim.yaml", "camera:\n  device_id: Blurmatch-SimCam-SIM01\n  trigger: {mode: on}\n"
                                    "trigger: {backend: sim}\n");
  auto sim = test::runBlurmatch({"config", "check", (dir / "sim.yaml").string(), "--kind", "rig"});
  EXPECT_EQ(sim.exitCode, 0) << sim.err;
  EXPECT_EQ(sim.err.find("warning:"), std::string::npos) << sim.err;
}

}  // namespace
}  // namespace blurmatch

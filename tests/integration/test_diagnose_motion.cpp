// `blurmatch diagnose --motion exposure` on continuous motion from hw_sim's
// trajectory scenes: each frame's motion is the marker's image velocity (from
// the poses and timestamps) times its reported exposure. A hidden exposure
// offset (the sensor integrates longer than the metadata says) is named as
// the missing effect, its offset recovered, and adding it completes the model;
// the same motion without the offset gets no verdict.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/integration/motion_scene.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using test::runBlurmatch;
using test::TempDir;

class DiagnoseMotion : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-diagnose-motion");
    for (const auto& [name, effects] : {std::pair<std::string, std::string>{"offset", "{exposure_offset: {offset_us: 4000}}"},
                                        {"plain", "{}"}}) {
      test::writeText(*dir_ / (name + ".yaml"), test::slidingMarkerScene("diagnose_motion", effects));
      const auto r = runBlurmatch({"simulate", "--scene", (*dir_ / (name + ".yaml")).string(), "--out",
                                   (*dir_ / name).string()});
      ASSERT_EQ(r.exitCode, 0) << r.err;
    }
  }
  static void TearDownTestSuite() { delete dir_; }
  static nlohmann::json diagnose(const std::string& session, std::vector<std::string> extra) {
    std::vector<std::string> args{"diagnose", (*dir_ / session).string(), "--motion", "exposure", "--json", "-"};
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = runBlurmatch(args);
    EXPECT_EQ(r.exitCode, 0) << r.err;
    return r.exitCode == 0 ? nlohmann::json::parse(r.out) : nlohmann::json::object();
  }
  static TempDir* dir_;
};
TempDir* DiagnoseMotion::dir_ = nullptr;

TEST_F(DiagnoseMotion, AHiddenExposureOffsetIsNamedAndRecovered) {
  const auto j = diagnose("offset", {});
  ASSERT_TRUE(j.contains("verdict"));
  EXPECT_EQ(j["verdict"]["missing_effect"], "exposure_offset") << j["verdict"]["reason"];
  ASSERT_FALSE(j["candidates"].empty());
  const auto& best = j["candidates"][0];
  EXPECT_EQ(best["effect"], "exposure_offset");
  EXPECT_NEAR(best["params"]["offset_us"].get<double>(), 4000.0, 300.0);
  EXPECT_LE(best["chi2_dof_after"].get<double>(), 1.1);
  EXPECT_GT(j["chi2_dof"].get<double>(), 2.0);  // the tied motion alone is far off
}

TEST_F(DiagnoseMotion, AddingTheOffsetCompletesTheModelAndPredictsEachFramesMotion) {
  const auto j = diagnose("offset", {"--effects", "+exposure_offset", "--no-candidates"});
  ASSERT_TRUE(j.contains("chi2_dof"));
  EXPECT_LE(j["chi2_dof"].get<double>(), 1.1);
  EXPECT_NEAR(j["params"]["exposure_offset"]["offset_us"].get<double>(), 4000.0, 300.0);
  // Measured (the estimator's free l) against predicted (velocity x (exposure + offset) / 2), per frame.
  int compared = 0;
  for (const auto& f : j["frames"]) {
    if (f["status"] != "ok" || !f["l_predicted_px"].is_number() || !f["l_measured_px"].is_number()) continue;
    EXPECT_NEAR(f["l_predicted_px"].get<double>(), f["l_measured_px"].get<double>(), 0.15) << f.dump();
    ++compared;
  }
  EXPECT_EQ(compared, 6);
}

TEST_F(DiagnoseMotion, TheSameMotionWithoutAnOffsetGetsNoVerdict) {
  const auto j = diagnose("plain", {});
  ASSERT_TRUE(j.contains("verdict"));
  EXPECT_TRUE(j["verdict"]["missing_effect"].is_null()) << j["verdict"]["reason"];
  EXPECT_EQ(j["verdict"]["unexplained"], false) << j["verdict"]["reason"];
  EXPECT_LE(j["chi2_dof"].get<double>(), 1.1);
  // The offset, tried as a candidate, comes out consistent with none.
  for (const auto& c : j["candidates"])
    if (c["effect"] == "exposure_offset") EXPECT_NEAR(c["params"]["offset_us"].get<double>(), 0.0, 150.0);
}

}  // namespace
}  // namespace blurmatch

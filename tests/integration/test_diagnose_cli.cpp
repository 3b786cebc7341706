// `blurmatch diagnose` end to end: a hw_sim session with a hidden response
// curve, the JSON contract, --effects, bad usage, and the HTML report opened
// in headless Chromium (skipped with a message where chromium is missing).
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using test::runBlurmatch;
using test::TempDir;

const char* kScene = R"(name: diagnose_gamma
seed: 4242
camera: {width: 320, height: 240, fx: 500.0, fy: 500.0, cx: 159.5, cy: 119.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 93, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {response_curve: {gamma: 1.6}}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.39, 0.15, 0.1], tvec: [0.004, -0.002, 0.50], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [2.94, -0.25, 0.6], tvec: [-0.008, 0.004, 0.52], exposure_us: 8000}
  - {r_px: 1.0, l_px: 2.0, theta_rad: 1.2, rvec: [3.24, 0.3, -0.3], tvec: [0.010, 0.006, 0.49], exposure_us: 8000}
)";

class DiagnoseCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-diagnose");
    test::writeText(*dir_ / "scene.yaml", kScene);
    const auto r = runBlurmatch({"simulate", "--scene", (*dir_ / "scene.yaml").string(), "--out", (*dir_ / "s").string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  static void TearDownTestSuite() { delete dir_; }
  static TempDir* dir_;
};
TempDir* DiagnoseCli::dir_ = nullptr;

TEST_F(DiagnoseCli, NamesTheHiddenResponseCurveAndRendersTheReport) {
  const auto json = (*dir_ / "d.json").string(), report = (*dir_ / "report").string();
  const auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--json", json, "--report", report});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(test::readText(json));
  EXPECT_EQ(j["model"], nlohmann::json({"defocus", "motion", "pixel_aperture", "photometry"}));
  for (const char* key : {"noise", "noise_sigma_dn", "chi2_dof", "rms_dn", "params", "candidates", "verdict", "frames"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["noise"].contains("read_dn"));
  EXPECT_TRUE(j["noise"].contains("shot_dn2_per_dn"));
  EXPECT_TRUE(j["params"]["defocus"].contains("r_px_sigma"));
  ASSERT_FALSE(j["candidates"].empty());
  EXPECT_EQ(j["candidates"][0]["effect"], "response_curve");
  for (size_t k = 1; k < j["candidates"].size(); ++k)
    EXPECT_LE(j["candidates"][k - 1]["delta_bic"].get<double>(), j["candidates"][k]["delta_bic"].get<double>());
  EXPECT_NEAR(j["candidates"][0]["params"]["gamma"].get<double>(), 1.6, 0.15);
  // Every candidate says how far its refit went; the best one was refit to convergence.
  for (const auto& c : j["candidates"]) EXPECT_GT(c["iterations"].get<int>(), 0) << c.dump();
  EXPECT_FALSE(j["candidates"][0]["screened"].get<bool>());
  EXPECT_TRUE(j["candidates"][0]["converged"].get<bool>());
  EXPECT_EQ(j["verdict"]["missing_effect"], "response_curve");
  // Whether anything is left unexplained after response_curve is checked in
  // NothingIsLeftUnexplainedAfterTheResponseCurve below (a known gap).
  EXPECT_EQ(j["frames"].size(), 3u);

  const std::filesystem::path html = std::filesystem::path(report) / "index.html";
  ASSERT_TRUE(std::filesystem::exists(html));
  const std::string page = test::readText(html);
  EXPECT_EQ(page.find("http://"), page.find("http://www.w3.org/2000/svg"));  // no network reference but the SVG namespace
  EXPECT_EQ(page.find("https://"), std::string::npos);
  if (std::system("command -v chromium > /dev/null 2>&1") != 0) GTEST_SKIP() << "chromium is not installed: the DOM check is skipped";
  TempDir profile("blurmatch-chromium");
  const auto dom = test::runProgram({"chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                                     "--no-first-run", "--disable-background-networking", "--disable-component-update",
                                     "--disable-sync", "--user-data-dir=" + profile.path().string(), "--dump-dom",
                                     "file://" + std::filesystem::absolute(html).string()});
  ASSERT_EQ(dom.exitCode, 0) << dom.err;
  EXPECT_NE(dom.out.find("id=\"missing-effect\">response_curve<"), std::string::npos) << dom.out.substr(0, 2000);
  EXPECT_NE(dom.out.find("<svg"), std::string::npos);
  EXPECT_NE(dom.out.find("Error ladder"), std::string::npos);
}

TEST_F(DiagnoseCli, AddingTheEffectCompletesTheModel) {
  const auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--effects", "+response_curve", "--no-candidates",
                               "--json", "-"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["model"].back(), "response_curve");
  EXPECT_LE(j["chi2_dof"].get<double>(), 1.1);
  EXPECT_NEAR(j["params"]["response_curve"]["gamma"].get<double>(), 1.6, 0.15);
  EXPECT_TRUE(j["verdict"]["missing_effect"].is_null());
  EXPECT_EQ(j["verdict"]["unexplained"], false) << j["verdict"]["reason"];
  // The noise through the fitted response: the linear signal's shot term is positive
  // (in the output signal the dark plateau is the noisier one under gamma > 1).
  ASSERT_TRUE(j.contains("noise_linear"));
  EXPECT_GT(j["noise_linear"]["shot_dn2_per_dn"].get<double>(), 0.0);
  ASSERT_GE(j["ladder"].size(), 2u);
  EXPECT_LT(j["ladder"][1]["chi2_dof"].get<double>(), j["ladder"][0]["chi2_dof"].get<double>());
}

TEST_F(DiagnoseCli, BadUsageExitsTwo) {
  auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--effects", "+no_such_effect"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("no_such_effect"), std::string::npos) << r.err;
  r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--effects", "+exposure_offset"});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("--motion exposure"), std::string::npos) << r.err;
  r = runBlurmatch({"diagnose", (*dir_ / "nothing").string()});
  EXPECT_EQ(r.exitCode, 2);
}

// A long session is fitted on at most --max-frames of its ok frames, spread
// evenly over it (bounded memory and time), and the output says so.
TEST_F(DiagnoseCli, MaxFramesFitsAnEvenSubsetAndSaysSo) {
  const auto json = (*dir_ / "subset.json").string();
  const auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--max-frames", "2", "--no-candidates", "--json", json});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("fitted 2 of the session's 3 ok frames"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(test::readText(json));
  EXPECT_EQ(j["session_ok_frames"], 3);
  EXPECT_EQ(j["max_frames"], 2);
  ASSERT_EQ(j["frames"].size(), 2u);
  EXPECT_EQ(j["frames"][0]["index"], 0);  // k * 3 / 2 for k = 0, 1
  EXPECT_EQ(j["frames"][1]["index"], 1);
  // Within the bound, every ok frame is fitted and nothing is said.
  const auto all = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--no-candidates"});
  ASSERT_EQ(all.exitCode, 0) << all.err;
  EXPECT_EQ(all.out.find("fitted "), std::string::npos) << all.out;
  EXPECT_EQ(runBlurmatch({"diagnose", (*dir_ / "s").string(), "--max-frames", "-1"}).exitCode, 2);
}

// hw_sim adds the noise in electrons, before the response: measured in the
// output signal alone (a line through the ink and paper plateaus) the edge
// band's variances were off, and chi2/dof after +response_curve stayed at 1.056,
// above the "unexplained" rule (1.05). With the noise taken through the fitted
// response into the linear signal nothing is left unexplained, and the linear
// noise line has a positive shot term, as a sensor's must.
TEST_F(DiagnoseCli, NothingIsLeftUnexplainedAfterTheResponseCurve) {
  const auto json = (*dir_ / "d2.json").string();
  const auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--json", json});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(test::readText(json));
  EXPECT_EQ(j["verdict"]["missing_effect"], "response_curve");
  EXPECT_EQ(j["verdict"]["unexplained"], false) << j["verdict"]["reason"];
  ASSERT_TRUE(j["candidates"][0].contains("chi2_dof_after"));
  EXPECT_LE(j["candidates"][0]["chi2_dof_after"].get<double>(), 1.05);
  // The model of this run has no response: its own noise stays in the output signal.
  EXPECT_FALSE(j.contains("noise_linear"));
}

// "None" means none (the trial's case: a leak of 0.08 gave chi2/dof 1.044 and
// the verdict "none" under a flat bound of 1.05). config/scenes/crosstalk_weak.yaml
// hides hw_sim's sensor_crosstalk at 0.08 in six frames: chi2 detects it, no
// candidate names it, and the verdict says "unexplained" with the bound and the
// structure scores; the same frames without it are "none" within the bound.
TEST(DiagnoseWeakEffect, ALeakNoCandidateNamesIsUnexplainedNotNone) {
  TempDir dir("blurmatch-diagnose-weak");
  const std::string weak = test::readText(test::sourceDir() / "config" / "scenes" / "crosstalk_weak.yaml");
  ASSERT_NE(weak.find("sensor_crosstalk: {fraction: 0.08}"), std::string::npos);
  test::writeText(dir / "clean.yaml", std::regex_replace(weak, std::regex("fraction: 0\\.08"), "fraction: 0.0"));
  for (const char* name : {"weak", "clean"}) {
    const std::string scene = std::string(name) == "weak"
                                  ? (test::sourceDir() / "config" / "scenes" / "crosstalk_weak.yaml").string()
                                  : (dir / "clean.yaml").string();
    auto r = runBlurmatch({"simulate", "--scene", scene, "--out", (dir / name).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
    r = runBlurmatch({"diagnose", (dir / name).string(), "--json", (dir / (std::string(name) + ".json")).string()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
    std::cout << name << ":\n" << r.out;
    const auto j = nlohmann::json::parse(test::readText(dir / (std::string(name) + ".json")));
    const auto& v = j["verdict"];
    EXPECT_TRUE(v["missing_effect"].is_null()) << v.dump();
    const double chi2 = v["chi2_dof"].get<double>(), bound = v["bound_chi2_dof"].get<double>();
    if (std::string(name) == "weak") {
      EXPECT_TRUE(v["unexplained"].get<bool>()) << v.dump();
      EXPECT_GT(chi2, bound);
      EXPECT_LT(chi2, 1.05) << "a weak effect: the old flat bound of 1.05 called it none";
      EXPECT_NE(v["reason"].get<std::string>().find("above what the noise explains"), std::string::npos);
      EXPECT_NE(v["reason"].get<std::string>().find("structure scores"), std::string::npos);
      EXPECT_NE(r.out.find("verdict: missing effect none; residuals unexplained (chi2/dof "), std::string::npos);
    } else {
      EXPECT_FALSE(v["unexplained"].get<bool>()) << v.dump();
      EXPECT_LE(chi2, bound);
      EXPECT_NE(v["reason"].get<std::string>().find("nothing is missing"), std::string::npos);
    }
  }
}

// --save-model after a step whose verdict still names a missing effect writes
// the model and says so, and the next command keeps the user's file name.
TEST_F(DiagnoseCli, SaveModelSaysWhatItWroteAndNextKeepsTheFileName) {
  const auto m = (*dir_ / "my-camera.yaml").string();
  const auto r = runBlurmatch({"diagnose", (*dir_ / "s").string(), "--save-model", m});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(m));
  EXPECT_NE(r.out.find("camera model written to " + m + " (defocus motion pixel_aperture photometry; chi2/dof "),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("it is incomplete: response_curve is missing"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--effects +response_curve --save-model " + m + "\n"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("--save-model camera.yaml"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace blurmatch

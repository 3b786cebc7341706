// The model loop end to end, as a user runs it: a hw_sim session with one
// hidden effect (8 frames, 640x480, fixed seed), `diagnose --effects +X
// --save-model M`, then `estimate --model M`: r, l and the distance back to the
// clean camera's accuracy, against hw_sim's truth (a brute-force renderer that
// shares no code with the estimator). The same estimate without the model is
// measured too, to show what the effect costs.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/accuracy.h"
#include "tests/support/scenes.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;
using test::TempDir;

// The model loop's scene (tests/support/scenes.h) with `effects` hidden in it.
std::string scene(const std::string& effects, const std::string& distortion = "[0, 0, 0, 0, 0]") {
  return test::modelLoopScene("model_loop", effects, distortion);
}

using test::Accuracy;

// The estimate JSON against truth.jsonl (tests/support/accuracy.h).
Accuracy accuracy(const std::filesystem::path& estimate, const std::filesystem::path& session) {
  return test::truthAccuracy(estimate, session, /*withDistance=*/true);
}

struct Case {
  std::string name, effects, added;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class ModelLoop : public ::testing::TestWithParam<Case> {};

TEST_P(ModelLoop, EstimateWithTheSavedModelIsBackToTheCleanCamerasAccuracy) {
  const Case& c = GetParam();
  TempDir dir("blurmatch-model-loop");
  test::writeText(dir / "scene.yaml", scene(c.effects));
  const auto s = (dir / "s").string(), m = (dir / "camera.yaml").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"estimate", s, "--json", (dir / "plain.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const Accuracy plain = accuracy(dir / "plain.json", s);

  r = runBlurmatch({"diagnose", s, "--effects", "+" + c.added, "--no-candidates", "--save-model", m});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::cout << r.out;
  EXPECT_NE(r.out.find("  " + c.added + ":"), std::string::npos) << "the fitted values are printed";
  EXPECT_NE(r.out.find("ladder: base"), std::string::npos);
  EXPECT_NE(r.out.find("blurmatch estimate " + s + " --model " + m), std::string::npos) << "the next command";
  const std::string model = test::readText(m);
  EXPECT_NE(model.find("format: blurmatch.camera_model/1"), std::string::npos);
  EXPECT_NE(model.find("  " + c.added + ": {"), std::string::npos) << model;

  r = runBlurmatch({"estimate", s, "--model", m, "--json", (dir / "model.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("camera model " + m + ": " + c.added), std::string::npos) << r.err;
  const Accuracy with = accuracy(dir / "model.json", s);
  std::cout << c.name << ": without the model median |r err| " << plain.medianR << " px, |l err| " << plain.medianL
            << " px, worst distance " << 100 * plain.worstDistance << " %; with it " << with.medianR << ", "
            << with.medianL << ", " << 100 * with.worstDistance << " %\n";
  EXPECT_EQ(with.frames, 8);
  EXPECT_LE(with.medianR, 0.03);
  EXPECT_LE(with.medianL, 0.05);
  EXPECT_LE(with.worstDistance, 0.0002);

  // composite takes the same file and says what it matched.
  r = runBlurmatch({"composite", s, "--model", m, "--object", "twin", "--cpu", "--out", (dir / "c").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("composited 8 of 8 frames"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(", " + c.added + " "), std::string::npos) << r.out;
}

INSTANTIATE_TEST_SUITE_P(
    HiddenEffects, ModelLoop,
    ::testing::Values(Case{"gamma18", "{response_curve: {gamma: 1.8}}", "response_curve"},
                      Case{"gamma24", "{response_curve: {gamma: 2.4}}", "response_curve"},
                      Case{"vignetting", "{vignetting: {k1: -0.4, k2: 0.0, cx: 460, cy: 330}}", "vignetting"},
                      Case{"gaussian", "{gaussian_blur: {sigma_px: 1.0}}", "gaussian_blur"}),
    [](const ::testing::TestParamInfo<Case>& i) { return i.param.name; });

// The off-centre vignetting is named by the diagnosis, and its centre found.
TEST(ModelLoopVignetting, OffCentreFallOffIsNamedAndItsCentreFitted) {
  TempDir dir("blurmatch-model-loop-vig");
  test::writeText(dir / "scene.yaml", scene("{vignetting: {k1: -0.4, k2: 0.0, cx: 460, cy: 330}}"));
  const auto s = (dir / "s").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"diagnose", s, "--json", (dir / "d.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("verdict: missing effect vignetting"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("next: blurmatch diagnose " + s + " --effects +vignetting"), std::string::npos) << r.out;
  r = runBlurmatch({"diagnose", s, "--effects", "+vignetting", "--no-candidates", "--json", (dir / "v.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto j = nlohmann::json::parse(test::readText(dir / "v.json"));
  EXPECT_LE(j["chi2_dof"].get<double>(), 1.05);
  const auto& v = j["params"]["vignetting"];
  EXPECT_NEAR(v["cx"].get<double>(), 460, 10);
  EXPECT_NEAR(v["cy"].get<double>(), 330, 10);
  EXPECT_NEAR(v["k1"].get<double>(), -0.4, 0.03);
  EXPECT_TRUE(v.contains("cx_sigma"));
}

// A calibrated lens (in session.json's intrinsics), no camera model: the sides
// and edges are fitted in undistorted geometry, and the pose is as good as an
// undistorted camera's. The frames put the marker towards the corners, where
// the lens moves it by several pixels.
TEST(ModelLoopDistortion, ACalibratedLensCostsNoAccuracy) {
  TempDir dir("blurmatch-model-loop-cal");
  test::writeText(dir / "scene.yaml", scene("{}", "[-0.25, 0.05, 0, 0, 0]"));
  const auto s = (dir / "s").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"estimate", s, "--json", (dir / "e.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const Accuracy a = accuracy(dir / "e.json", s);
  std::cout << "calibrated lens: median |r err| " << a.medianR << " px, |l err| " << a.medianL << " px, worst distance "
            << 100 * a.worstDistance << " %\n";
  EXPECT_EQ(a.frames, 8);
  EXPECT_LE(a.medianR, 0.03);
  EXPECT_LE(a.medianL, 0.05);
  EXPECT_LE(a.worstDistance, 0.0002);
}

// An uncalibrated lens (the session says none): named by adding
// lens_distortion, saved into the model's intrinsics, and estimated through.
TEST(ModelLoopDistortion, AnUncalibratedLensIsLearnedAndEstimatedThrough) {
  TempDir dir("blurmatch-model-loop-unc");
  test::writeText(dir / "scene.yaml", scene("{lens_distortion: {coeffs: [-0.3, 0.08, 0, 0, 0]}}"));
  const auto s = (dir / "s").string(), m = (dir / "camera.yaml").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"estimate", s, "--json", (dir / "plain.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const Accuracy plain = accuracy(dir / "plain.json", s);
  r = runBlurmatch({"diagnose", s, "--effects", "+lens_distortion", "--no-candidates", "--save-model", m});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(test::readText(m).find("  distortion: ["), std::string::npos) << "folded into the intrinsics";
  r = runBlurmatch({"estimate", s, "--model", m, "--json", (dir / "model.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const Accuracy with = accuracy(dir / "model.json", s);
  std::cout << "uncalibrated lens: without the model worst distance " << 100 * plain.worstDistance << " %; with it "
            << with.medianR << " px, " << with.medianL << " px, " << 100 * with.worstDistance << " %\n";
  EXPECT_GT(plain.worstDistance, 0.005) << "the lens matters here";
  EXPECT_EQ(with.frames, 8);
  EXPECT_LE(with.medianR, 0.03);
  EXPECT_LE(with.medianL, 0.05);
  EXPECT_LE(with.worstDistance, 0.0002);
  r = runBlurmatch({"composite", s, "--model", m, "--object", "twin", "--cpu", "--out", (dir / "c").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("composited 8 of 8 frames"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(", distortion ["), std::string::npos) << "drawn through the learned lens: " << r.out;
}

// Two hidden effects (a response curve and an off-centre vignetting): the
// diagnosis names one per step, the ladder falls, and the model of both
// brings the estimate back. Then `simulate --model` renders a clean scene as
// that camera sees it: truth carries the model's effects, and a diagnosis of
// the new session finds them again.
TEST(ModelLoopTwoEffects, DiagnosedInTwoStepsThenSimulatedThroughTheModel) {
  TempDir dir("blurmatch-model-loop-two");
  test::writeText(dir / "scene.yaml",
                  scene("{response_curve: {gamma: 2.0}, vignetting: {k1: -0.4, k2: 0.0, cx: 460, cy: 330}}"));
  const auto s = (dir / "s").string(), m = (dir / "camera.yaml").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;

  r = runBlurmatch({"diagnose", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("verdict: missing effect response_curve"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("next: blurmatch diagnose " + s + " --effects +response_curve "), std::string::npos) << r.out;
  r = runBlurmatch({"diagnose", s, "--effects", "+response_curve"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("verdict: missing effect vignetting"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("next: blurmatch diagnose " + s + " --effects +response_curve,+vignetting "), std::string::npos)
      << r.out;
  r = runBlurmatch({"diagnose", s, "--effects", "+response_curve,+vignetting", "--no-candidates", "--save-model", m,
                    "--json", (dir / "d.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("ladder: base"), std::string::npos);
  const auto d = nlohmann::json::parse(test::readText(dir / "d.json"));
  EXPECT_LE(d["chi2_dof"].get<double>(), 1.05);
  r = runBlurmatch({"estimate", s, "--model", m, "--json", (dir / "e.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const Accuracy a = accuracy(dir / "e.json", s);
  std::cout << "two effects, with the model: " << a.medianR << " px, " << a.medianL << " px, "
            << 100 * a.worstDistance << " %; chi2/dof " << d["chi2_dof"] << "\n";
  EXPECT_EQ(a.frames, 8);
  EXPECT_LE(a.medianR, 0.03);
  EXPECT_LE(a.medianL, 0.05);
  EXPECT_LE(a.worstDistance, 0.0002);

  // The clean scene through the model's camera.
  test::writeText(dir / "clean.yaml", scene("{}"));
  const auto s2 = (dir / "s2").string();
  r = runBlurmatch({"simulate", "--scene", (dir / "clean.yaml").string(), "--model", m, "--out", s2});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("response_curve, vignetting"), std::string::npos) << r.err;
  const double gamma = d["params"]["response_curve"]["gamma"].get<double>();
  std::istringstream truth(test::readText(fs::path(s2) / "truth.jsonl"));
  std::string line;
  ASSERT_TRUE(std::getline(truth, line));
  const auto t0 = nlohmann::json::parse(line);
  EXPECT_DOUBLE_EQ(t0["effects"]["response_curve"]["gamma"].get<double>(), gamma);
  EXPECT_DOUBLE_EQ(t0["effects"]["vignetting"]["cx"].get<double>(), d["params"]["vignetting"]["cx"].get<double>());
  r = runBlurmatch({"diagnose", s2, "--effects", "+response_curve,+vignetting", "--no-candidates", "--json",
                    (dir / "d2.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto d2 = nlohmann::json::parse(test::readText(dir / "d2.json"));
  EXPECT_LE(d2["chi2_dof"].get<double>(), 1.05) << "the model's noise, rendered, is the noise the fit expects";
  EXPECT_NEAR(d2["params"]["response_curve"]["gamma"].get<double>(), gamma,
              5 * d2["params"]["response_curve"]["gamma_sigma"].get<double>());
}

TEST(ModelLoopErrors, ABadModelFileIsRefusedNamingTheKey) {
  TempDir dir("blurmatch-model-loop-bad");
  test::writeText(dir / "scene.yaml", scene("{}"));
  const auto s = (dir / "s").string();
  ASSERT_EQ(runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s}).exitCode, 0);
  const std::string head = "format: blurmatch.camera_model/1\ncamera: {width: 640, height: 480, fx: 800, fy: 800, cx: 319.5, cy: 239.5}\n";
  struct Bad {
    std::string text, expect;
  };
  for (const Bad& b : {Bad{head + "effects:\n  response_curve: {gamma: 9}\n", "effects.response_curve.gamma"},
                       Bad{head + "effects:\n  no_such: {x: 1}\n", "effects.no_such: not an effect"},
                       Bad{head + "effects:\n  vignetting: {k1: -0.2, k7: 1}\n", "vignetting.k7: unknown parameter"},
                       Bad{"format: blurmatch.camera_model/9\n", "this build reads blurmatch.camera_model/1"},
                       Bad{"format: blurmatch.camera_model/1\ncamera: {width: 320, height: 240, fx: 400, fy: 400, cx: 159.5, cy: 119.5}\n",
                           "640x480"}}) {
    test::writeText(dir / "m.yaml", b.text);
    const auto r = runBlurmatch({"estimate", s, "--model", (dir / "m.yaml").string()});
    EXPECT_EQ(r.exitCode, 2) << b.text;
    EXPECT_NE(r.err.find(b.expect), std::string::npos) << r.err;
  }
  // simulate --model with another camera's model: refused before anything is written.
  const auto r = runBlurmatch(
      {"simulate", "--scene", (dir / "scene.yaml").string(), "--model", (dir / "m.yaml").string(), "--out", (dir / "x").string()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_NE(r.err.find("320x240 camera, the scene's is 640x480"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
}

}  // namespace
}  // namespace blurmatch

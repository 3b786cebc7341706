// A camera model against the session it is given (docs/camera-model.md, "Whose
// camera"): the model records the camera it came from, and a model of another
// camera is refused (size, bit depth, pixel format) or warned of (intrinsics,
// serial) by estimate and composite alike, through one loader that also takes a
// diagnosis JSON; a clipped frame stays `saturated` with a model; `config
// check` checks a camera model file. Sessions are hw_sim's (2 frames of
// 640x480, fixed seed).
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;
using test::TempDir;

std::string scene(double paperElectrons) {
  return R"(name: camera_model_cli
seed: 4343
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: )" +
         std::to_string(paperElectrons) + R"(, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: {}
frames:
  - {r_px: 1.0, l_px: 0.5, theta_rad: 0.3, rvec: [3.1416, 0, 0.1], tvec: [-0.05, -0.03, 0.60], exposure_us: 8000}
  - {r_px: 2.0, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.05, 0.03, 0.62], exposure_us: 8000}
)";
}

// A camera model file as `diagnose --save-model` writes it, with the camera
// section given.
std::string model(const std::string& camera, const std::string& effects = "{}") {
  return "format: blurmatch.camera_model/1\ncreated_by: \"blurmatch diagnose\"\ncamera: " + camera +
         "\nmodel: [defocus, motion, pixel_aperture, photometry]\neffects: " + effects + "\n";
}
const std::string kThisCamera =
    "{width: 640, height: 480, bit_depth: 8, pixel_format: Mono8, fx: 800, fy: 800, cx: 319.5, cy: 239.5}";

class CameraModelCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("blurmatch-camera-model-cli");
    test::writeText(*dir_ / "scene.yaml", scene(6000));
    auto r = runBlurmatch({"simulate", "--scene", (*dir_ / "scene.yaml").string(), "--out", s()});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string s() { return (*dir_ / "s").string(); }
  static std::string write(const std::string& name, const std::string& text) {
    test::writeText(*dir_ / name, text);
    return (*dir_ / name).string();
  }
  static TempDir* dir_;
};
TempDir* CameraModelCli::dir_ = nullptr;

// The trial's case: a model fitted on a camera with fx 820, cx 322, given to a
// session of fx 800, cx 319.5, was used without a word.
TEST_F(CameraModelCli, OtherIntrinsicsAreWarnedOfNamingWhatDiffers) {
  const auto m = write("fx820.yaml", model("{width: 640, height: 480, bit_depth: 8, pixel_format: Mono8, fx: 820, "
                                           "fy: 820, cx: 322, cy: 239.5}"));
  const auto r = runBlurmatch({"estimate", s(), "--model", m});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("warning: camera model " + m + ": the camera model's intrinsics are another camera's"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("fx 820 against the session's 800"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("cx 322 against the session's 319.5"), std::string::npos) << r.err;
  // simulate --model renders the scene as the model's camera: it says what of
  // the scene's camera that replaces.
  const auto sim = runBlurmatch({"simulate", "--scene", (*dir_ / "scene.yaml").string(), "--model", m, "--out",
                                 (*dir_ / "as820").string()});
  ASSERT_EQ(sim.exitCode, 0) << sim.err;
  EXPECT_NE(sim.err.find("the scene's camera (fx 800 fy 800, cx 319.5 cy 239.5) replaced by the model's: intrinsics "
                         "fx 820 fy 820 cx 322 cy 239.5"),
            std::string::npos)
      << sim.err;
  // Within the tolerance: no word.
  const auto near = write("near.yaml", model("{width: 640, height: 480, bit_depth: 8, pixel_format: Mono8, fx: 801, "
                                             "fy: 801, cx: 320, cy: 239}"));
  const auto q = runBlurmatch({"estimate", s(), "--model", near});
  ASSERT_EQ(q.exitCode, 0) << q.err;
  EXPECT_EQ(q.err.find("warning"), std::string::npos) << q.err;
}

TEST_F(CameraModelCli, AnotherBitDepthOrPixelFormatIsRefusedUnlessAcceptedAndAnotherSizeAlways) {
  const auto twelve = write("twelve.yaml", model("{width: 640, height: 480, bit_depth: 12, pixel_format: Mono12, "
                                                 "fx: 800, fy: 800, cx: 319.5, cy: 239.5}"));
  for (const char* verb : {"estimate", "composite"}) {
    std::vector<std::string> args = {verb, s(), "--model", twelve};
    if (std::string(verb) == "composite")
      args.insert(args.end(), {"--object", "twin", "--cpu", "--out", (*dir_ / "c12").string()});
    const auto r = runBlurmatch(args);
    EXPECT_EQ(r.exitCode, 2) << verb << ": " << r.err;
    EXPECT_NE(r.err.find("12-bit camera, the session's is 8-bit"), std::string::npos) << verb << ": " << r.err;
    EXPECT_NE(r.err.find("Mono12 camera, the session's is Mono8"), std::string::npos) << verb << ": " << r.err;
    EXPECT_NE(r.err.find("--foreign-model"), std::string::npos) << verb << ": " << r.err;
  }
  auto r = runBlurmatch({"estimate", s(), "--model", twelve, "--foreign-model"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("warning: camera model " + twelve + ": the camera model is of a 12-bit camera, the session's "
                       "is 8-bit"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("(used anyway: --foreign-model)"), std::string::npos) << r.err;
  const auto small = write("small.yaml", model("{width: 320, height: 240, bit_depth: 8, pixel_format: Mono8, fx: 400, "
                                               "fy: 400, cx: 159.5, cy: 119.5}"));
  r = runBlurmatch({"estimate", s(), "--model", small, "--foreign-model"});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_NE(r.err.find("320x240 camera, the session's is 640x480"), std::string::npos) << r.err;
}

// A session that records its camera's serial (as capture writes it from the
// camera's identity) against a model of another serial.
TEST_F(CameraModelCli, AnotherSerialIsWarnedOf) {
  const fs::path copy = *dir_ / "serial";
  fs::copy(s(), copy, fs::copy_options::recursive);
  auto info = nlohmann::json::parse(test::readText(copy / "session.json"));
  info["acquisition"] = {{"device_id", "Acme-Cam-S100"}, {"serial", "S100"}};
  test::writeText(copy / "session.json", info.dump(1));
  const auto other = write("s200.yaml", model("{width: 640, height: 480, bit_depth: 8, pixel_format: Mono8, "
                                              "device_id: Acme-Cam-S200, serial: S200, fx: 800, fy: 800, cx: 319.5, "
                                              "cy: 239.5}"));
  auto r = runBlurmatch({"estimate", copy.string(), "--model", other});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("the camera model is of the camera with serial S200, the session's has serial S100"),
            std::string::npos)
      << r.err;
  const auto same = write("s100.yaml", model("{width: 640, height: 480, bit_depth: 8, pixel_format: Mono8, serial: S100, "
                                             "fx: 800, fy: 800, cx: 319.5, cy: 239.5}"));
  r = runBlurmatch({"estimate", copy.string(), "--model", same});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  // --save-model records the session's device id and serial.
  const auto saved = (*dir_ / "serial-saved.yaml").string();
  r = runBlurmatch({"diagnose", copy.string(), "--no-candidates", "--save-model", saved});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const std::string text = test::readText(saved);
  EXPECT_NE(text.find("  device_id: \"Acme-Cam-S100\"\n  serial: \"S100\"\n"), std::string::npos) << text;
  r = runBlurmatch({"config", "check", saved});
  EXPECT_NE(r.out.find("Mono8 camera, serial S100;"), std::string::npos) << r.out;
}

// A file written before models recorded their camera still loads, with a note.
TEST_F(CameraModelCli, AnOldModelWithoutTheRecordLoadsWithANote) {
  const auto old = write("old.yaml", model("{width: 640, height: 480, bit_depth: 8, fx: 800, fy: 800, cx: 319.5, cy: 239.5}",
                                           "{response_curve: {gamma: 1.0}}"));
  const auto r = runBlurmatch({"estimate", s(), "--model", old});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("note: camera model " + old + ": it records no camera beyond its size"), std::string::npos)
      << r.err;
  const auto c = runBlurmatch({"config", "check", old});
  EXPECT_EQ(c.exitCode, 0) << c.err;
  EXPECT_NE(c.out.find(old + ": valid (camera model of a 640x480 8-bit camera"), std::string::npos) << c.out;
  EXPECT_NE(c.err.find("records no camera"), std::string::npos) << c.err;
}

// --save-model records the session's camera; estimate takes the diagnosis JSON
// that composite takes (one loader).
TEST_F(CameraModelCli, TheSavedModelRecordsItsCameraAndEstimateTakesADiagnosisJson) {
  const auto m = (*dir_ / "saved.yaml").string(), j = (*dir_ / "d.json").string();
  auto r = runBlurmatch({"diagnose", s(), "--no-candidates", "--save-model", m, "--json", j});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const std::string text = test::readText(m);
  EXPECT_NE(text.find("  pixel_format: \"Mono8\"\n"), std::string::npos) << text;
  EXPECT_NE(text.find("  source: \"hw_sim:camera_model_cli\"\n"), std::string::npos) << text;
  r = runBlurmatch({"estimate", s(), "--model", m});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("note"), std::string::npos) << r.err;
  r = runBlurmatch({"estimate", s(), "--model", j});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("a diagnosis JSON records no camera"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("estimated 2 of 2 frames"), std::string::npos) << r.out;
  r = runBlurmatch({"composite", s(), "--model", j, "--object", "twin", "--cpu", "--out", (*dir_ / "cj").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("a diagnosis JSON records no camera"), std::string::npos) << r.err;
  // config check knows the file by its format line, whatever its name.
  r = runBlurmatch({"config", "check", m});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("valid (camera model of a 640x480 8-bit Mono8 camera, hw_sim:camera_model_cli"),
            std::string::npos)
      << r.out;
  const auto bad = write("camera.yaml", model(kThisCamera, "{vignetting: {k1: -0.2, k7: 1}}"));
  r = runBlurmatch({"config", "check", bad});
  EXPECT_EQ(r.exitCode, 2) << r.out;
  EXPECT_NE(r.err.find("vignetting.k7: unknown parameter"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find(bad + ": invalid"), std::string::npos) << r.out;
}

// The trial's case: a clipped frame was `saturated` without a model and `ok`
// (with a biased r) with one whose vignetting lifted the clipped paper off full
// scale. The status is the raw frame's, model or not.
TEST(CameraModelSaturation, AClippedFrameIsSaturatedWithAModelAsWithout) {
  TempDir dir("blurmatch-camera-model-clipped");
  test::writeText(dir / "scene.yaml", scene(11000));  // the paper beyond the full well: clipped
  const auto s = (dir / "s").string();
  auto r = runBlurmatch({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", s});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  test::writeText(dir / "m.yaml", model(kThisCamera, "{response_curve: {gamma: 2.0}, vignetting: {k1: -0.4, k2: 0.0, "
                                                     "cx: 460, cy: 330}}"));
  r = runBlurmatch({"estimate", s, "--json", (dir / "plain.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runBlurmatch({"estimate", s, "--model", (dir / "m.yaml").string(), "--json", (dir / "model.json").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const auto plain = nlohmann::json::parse(test::readText(dir / "plain.json"));
  const auto with = nlohmann::json::parse(test::readText(dir / "model.json"));
  ASSERT_EQ(plain["frames"].size(), 2u);
  ASSERT_EQ(with["frames"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(plain["frames"][i]["status"], "saturated") << plain["frames"][i].dump();
    EXPECT_EQ(with["frames"][i]["status"], "saturated") << with["frames"][i].dump();
    EXPECT_EQ(with["frames"][i]["message"], plain["frames"][i]["message"]);
    EXPECT_FALSE(with["frames"][i].contains("psf")) << "no estimate of a clipped frame";
  }
  // The unclipped frames of the same scene are estimated with the same model.
  TempDir fine("blurmatch-camera-model-unclipped");
  test::writeText(fine / "scene.yaml", scene(6000));
  ASSERT_EQ(runBlurmatch({"simulate", "--scene", (fine / "scene.yaml").string(), "--out", (fine / "s").string()}).exitCode, 0);
  r = runBlurmatch({"estimate", (fine / "s").string(), "--model", (dir / "m.yaml").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.out.find("estimated 2 of 2 frames"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace blurmatch

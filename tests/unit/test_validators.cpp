// The shared validators (config/validators.h), and that every reader of the
// concept uses them: scenes, camera models, diagnosis JSON, rigs, calibrations
// and sessions refuse the same physically impossible values, naming the file and
// the field. Each case was accepted, or said unclearly, before the validators.
#include <cstdint>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "acquisition/calibration.h"
#include "config/config.h"
#include "config/effect_gain.h"
#include "config/effect_vocabulary.h"
#include "config/validators.h"
#include "hw_sim/scene.h"
#include "session/camera_model_file.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using validators::Check;

std::string text(const Check& c) { return c ? c->toString() : std::string("(accepted)"); }

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

// --- the validators --------------------------------------------------------

// The validator on a vignetting-shaped field (the test's own formula:
// 1 + k1 rho^2 + k2 rho^4, rho the distance from (cx, cy) over half the diagonal).
Check vignettingGain(double k1, double k2, double cx, double cy, int width, int height) {
  const double half2 = 0.25 * (double(width) * width + double(height) * height);
  auto gain = [=](double x, double y) {
    const double s = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / half2;
    return 1.0 + k1 * s + k2 * s * s;
  };
  return validators::gainField(gain, cx, cy, {{"k1", k1}, {"k2", k2}, {"cx", cx}, {"cy", cy}}, width, height);
}

TEST(Validators, AGainFieldMustStayPositiveOverTheWholeFrame) {
  // k1 -1 centred at a corner: the far corner is at rho 2, gain 1 - 4.
  const Check corner = vignettingGain(-1.0, 0.0, 0.0, 0.0, 640, 480);
  ASSERT_TRUE(corner);
  EXPECT_EQ(corner->field, "k1");
  EXPECT_CONTAINS(corner->text, "falls to -2.99");
  // k1 = k2 = -1 at the centre: 1 - 1 - 1 at the corners.
  EXPECT_TRUE(vignettingGain(-1.0, -1.0, 319.5, 239.5, 640, 480)) << "k1 = k2 = -1";
  // The corners fine (gain 0.1), the polynomial's minimum between them is not (0.04 at rho^2 0.8).
  const Check extremum = vignettingGain(-2.4, 1.5, 319.5, 239.5, 640, 480);
  ASSERT_TRUE(extremum);
  EXPECT_CONTAINS(extremum->text, "falls to 0.04");
  // What a real lens does passes, off centre too.
  EXPECT_FALSE(vignettingGain(-0.4, 0.0, 460, 330, 640, 480)) << text(vignettingGain(-0.4, 0, 460, 330, 640, 480));
  EXPECT_FALSE(vignettingGain(-0.3, 0.05, 319.5, 239.5, 640, 480));
  // A centre far outside the frame: only the frame's own rho range counts.
  EXPECT_FALSE(vignettingGain(-0.001, 0.0, 5000, 5000, 640, 480));
  EXPECT_TRUE(vignettingGain(-0.01, 0.0, 5000, 5000, 640, 480));
  EXPECT_TRUE(vignettingGain(std::nan(""), 0.0, 0, 0, 640, 480));
}

TEST(Validators, AModelsGainFieldIsJudgedByTheEffectsOwnGain) {
  // The camera model's reader asks the effect (its gain hook), not its name.
  const vocab::EffectGain gain = vocab::effectGain("vignetting");
  ASSERT_TRUE(gain);
  const vocab::GainFrame frame{640, 480, 319.5, 239.5};
  EXPECT_DOUBLE_EQ(gain({-0.3, 0.0, 319.5, 239.5}, frame, 319.5, 239.5), 1.0);
  // At a corner, rho^2 = 1 - tiny: 1 - 0.3 rho^2 + 0.1 rho^4 (of the effect's own formula).
  const double s = (319.5 * 319.5 + 239.5 * 239.5) / (0.25 * (640.0 * 640 + 480.0 * 480));
  EXPECT_NEAR(gain({-0.3, 0.1, 319.5, 239.5}, frame, 639.0, 479.0), 1.0 - 0.3 * s + 0.1 * s * s, 1e-12);
  EXPECT_FALSE(vocab::effectGain("gaussian_blur")) << "an effect without a gain hook has none";
}

TEST(Validators, AnImageSizeIsAnIntegerWithinTheSessionLimits) {
  EXPECT_FALSE(validators::imageSize(640, 480));
  const Check fractional = validators::imageSize(640.7, 480);
  ASSERT_TRUE(fractional);
  EXPECT_EQ(fractional->field, "width");
  EXPECT_CONTAINS(fractional->text, "640.7 is not an integer");
  const Check big = validators::imageSize(65535, 65535);
  ASSERT_TRUE(big);
  EXPECT_CONTAINS(big->text, "out of range [1, 32768]");
  EXPECT_FALSE(validators::imageSize(32768, 2048));  // 64 Mpx exactly
  EXPECT_CONTAINS(text(validators::imageSize(32768, 4096)), "a frame is at most 64 Mpx");
  EXPECT_TRUE(validators::imageSize(0, 480));
  EXPECT_TRUE(validators::imageSize(1e10, 480));
}

TEST(Validators, ABitDepthIsAnIntegerFrom1To16) {
  EXPECT_FALSE(validators::bitDepth(1));
  EXPECT_FALSE(validators::bitDepth(12));
  EXPECT_FALSE(validators::bitDepth(16));
  EXPECT_CONTAINS(text(validators::bitDepth(8.9)), "bit_depth: 8.9 is not an integer from 1 to 16");
  EXPECT_TRUE(validators::bitDepth(0));
  EXPECT_TRUE(validators::bitDepth(17));
}

TEST(Validators, IntrinsicsAreFiniteAndSaneForTheImage) {
  auto with = [](auto change) {
    validators::Intrinsics k;
    k.fx = 800, k.fy = 800, k.cx = 319.5, k.cy = 239.5;
    change(k);
    return validators::intrinsics(k, 640, 480);
  };
  EXPECT_FALSE(with([](auto&) {}));
  EXPECT_EQ(with([](auto& k) { k.fx = 1e-300; })->field, "fx");
  EXPECT_EQ(with([](auto& k) { k.fy = 1e308; })->field, "fy");
  EXPECT_CONTAINS(text(with([](auto& k) { k.fx = 1e308; })), "times the image's longer side, 640 px");
  EXPECT_EQ(with([](auto& k) { k.cx = -5000; })->field, "cx");
  EXPECT_EQ(with([](auto& k) { k.skew = 7; })->field, "skew");
  EXPECT_FALSE(with([](auto& k) { k.skew = 1e-4; }));
  EXPECT_EQ(with([](auto& k) { k.lastRow[2] = 7; })->field, "K[2][2]");
  EXPECT_EQ(with([](auto& k) { k.distortion[0] = 1e300; })->field, "distortion[0]");
  EXPECT_EQ(with([](auto& k) { k.cy = std::numeric_limits<double>::infinity(); })->field, "cy");
  EXPECT_FALSE(with([](auto& k) { k.fx = k.fy = 4.0; }));  // implausible, not impossible: the estimator's call
}

TEST(Validators, ANoiseModelHasNoNegativeVariance) {
  EXPECT_FALSE(validators::noiseModel(0.9, 0.021, 255));
  EXPECT_FALSE(validators::noiseModel(3.0, -0.01, 255));  // a negative slope the plateaus measure through a response
  EXPECT_EQ(validators::noiseModel(-1.0, 0.0, 255)->field, "read_dn");
  EXPECT_EQ(validators::noiseModel(0.5, -1.0, 255)->field, "shot_dn2_per_dn");
}

TEST(Validators, AMarkerIsOneMillimetreToTenMetres) {
  EXPECT_FALSE(validators::markerSize(0.1));
  EXPECT_CONTAINS(text(validators::markerSize(1e308)), "size_m: 1e+308 is out of range [0.001, 10]");
  EXPECT_TRUE(validators::markerSize(0.0));
}

TEST(Validators, ATimestampSeriesIsMonotonicWithASaneSpan) {
  using S = std::vector<std::pair<int64_t, int64_t>>;
  auto ok = validators::timestampSeries(S{{0, 100}, {1, 200}, {2, 300}});
  EXPECT_TRUE(ok.monotonic());
  EXPECT_TRUE(ok.describe().empty());
  auto back = validators::timestampSeries(S{{0, 300}, {1, 200}, {2, 100}});
  EXPECT_EQ(back.backwards, 2);
  EXPECT_CONTAINS(back.describe(), "runs backwards 2 times (first at frame 1)");
  auto equal = validators::timestampSeries(S{{0, 5}, {1, 5}, {2, 5}});
  EXPECT_TRUE(equal.allEqual);
  EXPECT_CONTAINS(equal.describe(), "the same in all 3 frames");
  auto repeat = validators::timestampSeries(S{{0, 5}, {1, 6}, {2, 6}, {3, 7}});
  EXPECT_CONTAINS(repeat.describe(), "repeats 1 time (first at frame 2)");
  // The whole int64 range: no overflow, a span of 584 years, said to be absurd.
  auto wide = validators::timestampSeries(
      S{{0, std::numeric_limits<int64_t>::min()}, {1, std::numeric_limits<int64_t>::max()}});
  EXPECT_GT(wide.spanS, 1.8e10);
  EXPECT_TRUE(wide.spanAbsurd);
  EXPECT_CONTAINS(wide.describe(), "more than ten years");
}

TEST(Validators, TextFromFilesIsEscapedForTheTerminal) {
  EXPECT_EQ(validators::escapeForTerminal("hw_sim:clean"), "hw_sim:clean");
  EXPECT_EQ(validators::escapeForTerminal("a\x1b[2Jb"), "a\\x1b[2Jb");
  EXPECT_EQ(validators::escapeForTerminal("bell\a del\x7f"), "bell\\x07 del\\x7f");
  EXPECT_EQ(validators::escapeForTerminal("csi\xc2\x9b" "31m"), "csi\\u009b31m");  // C1 as UTF-8
  EXPECT_EQ(validators::escapeForTerminal("lone\x9b" "31m"), "lone\\x9b31m");       // C1 as a raw byte
  EXPECT_EQ(validators::escapeForTerminal("two\nlines\r"), "two\\nlines\\r");
  EXPECT_EQ(validators::escapeForTerminal("tab\tkept, \xc2\xb5m and \xe2\x82\xac kept"), "tab\tkept, \xc2\xb5m and \xe2\x82\xac kept");
}

// --- every reader uses them -------------------------------------------------

constexpr const char* kModel = R"(format: blurmatch.camera_model/1
camera:
  width: 640
  height: 480
  bit_depth: 8
  fx: 800
  fy: 800
  cx: 319.5
  cy: 239.5
  distortion: [0, 0, 0, 0, 0]
model: [defocus, motion, vignetting]
effects:
  vignetting: {k1: -0.3, k2: 0, cx: 319.5, cy: 239.5}
noise: {read_dn: 0.9, shot_dn2_per_dn: 0.021}
)";

TEST(ValidatorsInReaders, ACameraModelRefusesWhatNoCameraHas) {
  ASSERT_TRUE(session::parseCameraModel(kModel, "m.yaml")) << session::parseCameraModel(kModel, "m.yaml").status().message();
  auto refused = [](const std::string& from, const std::string& to) {
    auto m = session::parseCameraModel(replaced(kModel, from, to), "m.yaml");
    EXPECT_FALSE(m) << from << " -> " << to;
    return m ? std::string() : m.status().message();
  };
  EXPECT_CONTAINS(refused("width: 640", "width: 640.7"), "m.yaml: camera.width: 640.7 is not an integer");
  EXPECT_CONTAINS(refused("bit_depth: 8", "bit_depth: 8.9"), "m.yaml: camera.bit_depth: 8.9 is not an integer");
  EXPECT_CONTAINS(refused("fx: 800", "fx: 1e-300"), "m.yaml: camera.fx: 1e-300 is out of range");
  EXPECT_CONTAINS(refused("cx: 319.5", "cx: -5000"), "m.yaml: camera.cx: -5000 is out of range");
  EXPECT_CONTAINS(refused("{k1: -0.3, k2: 0, cx: 319.5, cy: 239.5}", "{k1: -1, k2: 0, cx: 0, cy: 0}"),
                  "m.yaml: effects.vignetting.k1: the gain");
  EXPECT_CONTAINS(refused("{k1: -0.3, k2: 0, cx: 319.5, cy: 239.5}", "{k1: -1, k2: -1, cx: 319.5, cy: 239.5}"),
                  "must stay >= 0.05 over the whole frame");
  EXPECT_CONTAINS(refused("read_dn: 0.9, shot_dn2_per_dn: 0.021", "read_dn: 0.1, shot_dn2_per_dn: -1"),
                  "m.yaml: noise.shot_dn2_per_dn");
}

TEST(ValidatorsInReaders, ADiagnosisJsonRefusesAGainThatGoesNegative) {
  session::SessionInfo info;
  info.camera.width = 640, info.camera.height = 480;
  info.camera.intrinsics = session::Intrinsics{800, 800, 319.5, 239.5, {}};
  const std::string good = R"({"model": ["defocus", "motion", "vignetting"], "params": {"vignetting": {"k1": -0.3, "k2": 0.0}}})";
  EXPECT_TRUE(session::cameraModelFromDiagnosisJson(good, "d.json", info));
  const std::string bad = R"({"model": ["defocus", "motion", "vignetting"], "params": {"vignetting": {"k1": -1.0, "k2": -1.0}}})";
  auto m = session::cameraModelFromDiagnosisJson(bad, "d.json", info);
  ASSERT_FALSE(m);
  EXPECT_CONTAINS(m.status().message(), "d.json: params.vignetting.k1: the gain");
}

constexpr const char* kScene = R"(name: v
camera: {width: 320, height: 240, fx: 400.0, fy: 400.0, cx: 159.5, cy: 119.5, bit_depth: 8}
marker: {size_m: 0.10, id: 7}
effects: {vignetting: {k1: -0.3}}
frames:
  - {r_px: 1.0, l_px: 1.0, theta_rad: 0.3, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 8000}
)";

TEST(ValidatorsInReaders, ASceneRefusesWhatNoCameraHas) {
  ASSERT_TRUE(hwsim::parseScene(kScene, "s.yaml")) << hwsim::parseScene(kScene, "s.yaml").status().message();
  auto refused = [](const std::string& from, const std::string& to) {
    auto s = hwsim::parseScene(replaced(kScene, from, to), "s.yaml");
    EXPECT_FALSE(s) << from << " -> " << to;
    return s ? std::string() : s.status().message();
  };
  EXPECT_CONTAINS(refused("{k1: -0.3}", "{k1: -1, k2: -1}"), "effects.vignetting.k1: the gain");
  EXPECT_CONTAINS(refused("{k1: -0.3}", "{k1: -1, cx: 0, cy: 0}"), "effects.vignetting.k1: the gain");
  EXPECT_CONTAINS(refused("fx: 400.0", "fx: 1e-300"), "camera.fx");
  EXPECT_CONTAINS(refused("size_m: 0.10", "size_m: 1e308"), "marker.size_m");
  // rvec 1e300: named as such, not "behind the camera (centre depth -nan m)".
  const std::string rvec = refused("rvec: [3.1416, 0, 0]", "rvec: [1e300, 0, 0]");
  EXPECT_CONTAINS(rvec, "rvec[0]: 1e+300 is out of range [-100, 100]");
  EXPECT_EQ(rvec.find("nan"), std::string::npos) << rvec;
  // Timestamps that repeat: a frame 0 ns after the one before.
  EXPECT_CONTAINS(refused("exposure_us: 8000}", "exposure_us: 8000, dt_ns: 0}"), "frames[0].dt_ns: must be in [1, ");
  // A name that would make session.json larger than its readers take.
  const std::string name = refused("name: v", "name: " + std::string(4'000'000, 'n'));
  EXPECT_CONTAINS(name, "a scene's name is at most 1024 bytes");
}

TEST(ValidatorsInReaders, ARigCameraIsWithinTheSessionLimits) {
  auto rig = loadRigConfigFromString("camera: {width: 65535, height: 65535}\n", "rig.yaml");
  ASSERT_TRUE(rig) << rig.status().message();
  const ValidationResult r = validate(*rig);
  EXPECT_FALSE(r.usable());
  EXPECT_CONTAINS(r.toStatus().message(), "rig.camera.width: 65535 is out of range [1, 32768]");
  auto marker = loadRigConfigFromString("marker: {size_m: 1e308}\n", "rig.yaml");
  ASSERT_TRUE(marker);
  EXPECT_CONTAINS(validate(*marker).toStatus().message(), "rig.marker.size_m: 1e+308 is out of range [0.001, 10]");
}

TEST(ValidatorsInReaders, ACalibrationRefusesWhatNoLensHas) {
  test::TempDir dir("blurmatch-validators");
  const std::string base = R"(image_width: 640
image_height: 480
camera_matrix: {rows: 3, cols: 3, data: [800, 0, 319.5, 0, 800, 239.5, 0, 0, 1]}
distortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.01, 0, 0, 0]}
)";
  auto load = [&](const std::string& text) {
    test::writeText(dir.path() / "c.yaml", text);
    return acquisition::loadIntrinsics(dir.path() / "c.yaml", 640, 480);
  };
  ASSERT_TRUE(load(base)) << load(base).status().message();
  auto refused = [&](const std::string& from, const std::string& to) {
    auto k = load(replaced(base, from, to));
    EXPECT_FALSE(k) << from << " -> " << to;
    return k ? std::string() : k.status().message();
  };
  EXPECT_CONTAINS(refused("-0.1, 0.01", "1e300, 0.01"), "distortion_coefficients[0]: 1e+300 is out of range [-100, 100]");
  EXPECT_CONTAINS(refused("800, 0, 319.5", "800, 7, 319.5"), "camera_matrix[0][1] (skew): 7");
  EXPECT_CONTAINS(refused("0, 0, 1]", "0, 0, 7]"), "camera_matrix[2][2]: 7 must be 1");
  EXPECT_CONTAINS(refused("[800, 0", "[1e-300, 0"), "camera_matrix[0][0] (fx): 1e-300 is out of range");
  // image_width 1e10: the key and its range, not "bad conversion".
  const std::string width = refused("image_width: 640", "image_width: 1e10");
  EXPECT_CONTAINS(width, "image_width: 10000000000 is out of range [1, 32768]");
  EXPECT_EQ(width.find("bad conversion"), std::string::npos) << width;
  EXPECT_CONTAINS(refused("image_width: 640", "image_width: 640.5"), "image_width: 640.5 is not an integer");
}

TEST(ValidatorsInReaders, ASessionLeavesOutAbsurdIntrinsicsAndMarkerSizesNamingThem) {
  auto info = [](const std::string& camera, const std::string& marker) {
    return nlohmann::json::parse(R"({"format": "blurmatch.session/1", "source": "t", "camera": {"width": 640, "height": 480, "bit_depth": 8, )" +
                                 camera + R"(}, "marker": {"size_m": )" + marker + R"(, "id": 7}})");
  };
  auto good = session::sessionInfoFromJson(info(R"("fx": 800, "fy": 800, "cx": 319.5, "cy": 239.5)", "0.1"), "s.json");
  ASSERT_TRUE(good);
  EXPECT_TRUE(good->camera.intrinsics);
  EXPECT_TRUE(good->refused.empty());
  for (const char* camera : {R"("fx": 1e-300, "fy": 800, "cx": 319.5, "cy": 239.5)",
                             R"("fx": 1e308, "fy": 1e308, "cx": 319.5, "cy": 239.5)",
                             R"("fx": 800, "fy": 800, "cx": -5000, "cy": 239.5)"}) {
    auto s = session::sessionInfoFromJson(info(camera, "0.1"), "s.json");
    ASSERT_TRUE(s) << camera;
    EXPECT_FALSE(s->camera.intrinsics) << camera;
    ASSERT_EQ(s->refused.size(), 1u) << camera;
    EXPECT_CONTAINS(s->refused[0], "s.json: camera.");
    EXPECT_CONTAINS(s->refused[0], "the PSF is estimated, the pose is not");
  }
  auto marker = session::sessionInfoFromJson(info(R"("fx": 800, "fy": 800, "cx": 319.5, "cy": 239.5)", "1e308"), "s.json");
  ASSERT_TRUE(marker);
  EXPECT_FALSE(marker->marker->sizeM);
  ASSERT_EQ(marker->refused.size(), 1u);
  EXPECT_CONTAINS(marker->refused[0], "s.json: marker.size_m: 1e+308 is out of range [0.001, 10]");
}

// docs/hw_sim.md gives the range the code takes (it said 0.1..10 while the
// vocabulary refuses below 0.2).
TEST(ValidatorsInDocs, TheHwSimPageGivesTheResponseCurvesRangeAsTheCodeTakesIt) {
  const std::string page = test::readText(test::sourceDir() / "docs" / "hw_sim.md");
  const std::string key = "| `response_curve` | `gamma` ";
  const size_t at = page.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::string range = page.substr(at + key.size(), page.find(' ', at + key.size()) - at - key.size());
  const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find("response_curve");
  ASSERT_TRUE(spec);
  const int k = spec->paramIndex("gamma");
  ASSERT_GE(k, 0);
  const auto& p = spec->params[size_t(k)];
  EXPECT_EQ(range, validators::formatValue(p.lower) + ".." + validators::formatValue(p.upper));
}

}  // namespace
}  // namespace blurmatch

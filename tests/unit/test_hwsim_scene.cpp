// Scene files: the default scene, trajectories, and bad scenes that must fail
// with an error naming the key path and the line.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::hwsim {
namespace {

const std::string kBase = R"(name: t
camera: {width: 320, height: 240, fx: 400}
marker: {size_m: 0.1, id: 3}
)";

std::string frame(const std::string& extra) {
  return "frames:\n  - {r_px: 1.0, l_px: 0.5, theta_rad: 0.3, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]" + extra + "}\n";
}

Status parseError(const std::string& yaml) {
  auto s = parseScene(yaml, "bad.yaml");
  if (s.hasValue()) return Status::ok();
  return s.status();
}

void expectError(const std::string& yaml, const std::string& needle1, const std::string& needle2 = "") {
  const Status s = parseError(yaml);
  ASSERT_FALSE(s.isOk()) << yaml;
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(needle1), std::string::npos) << s.message();
  if (!needle2.empty()) EXPECT_NE(s.message().find(needle2), std::string::npos) << s.message();
}

TEST(HwSimScene, DefaultSceneParses) {
  auto s = parseScene(defaultSceneYaml(), "default");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  EXPECT_EQ(s->frames.size(), 12u);
  EXPECT_EQ(s->camera.width, 640);
  EXPECT_EQ(s->marker.id, 7);
  EXPECT_GT(s->frames[1].timestampNs, s->frames[0].timestampNs);
}

TEST(HwSimScene, GoodSceneParses) {
  auto s = parseScene(kBase + frame(""), "ok.yaml");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  EXPECT_DOUBLE_EQ(s->camera.cx, 159.5);
  EXPECT_DOUBLE_EQ(s->frames[0].rPx, 1.0);
}

TEST(HwSimScene, BadScenesNameTheKeyAndLine) {
  expectError(kBase + "frames:\n  - {r_px: -1, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n", "frames[0].r_px", "must be >= 0");
  expectError(kBase + "frames:\n  - {rvec: [3.1416, 0, 0], tvec: [0, 0, -0.6]}\n", "behind the camera");
  expectError(kBase + "frames:\n  - {rvec: [3.1416, 0, 0], tvec: [0.2, 0, 0.6]}\n", "leaves the 320x240 frame");
  expectError(kBase + "frames:\n  - {rvec: [0, 0, 0], tvec: [0, 0, 0.6]}\n", "faces away");
  expectError(kBase + "effects: {blur_of_doom: {}}\n" + frame(""), "effects.blur_of_doom", "unknown effect");
  expectError(kBase + "effects: {response_curve: {gamma: 0}}\n" + frame(""), "effects.response_curve.gamma", "line 4");
  expectError(kBase + "effects: {gaussian_blur: {sigma: 1}}\n" + frame(""), "effects.gaussian_blur.sigma", "unknown key");
  expectError(kBase + "colour: red\n" + frame(""), "colour", "unknown key");
  expectError(kBase + frame(", shutter: 3"), "frames[0].shutter", "line 5");
  expectError("camera: {width: 320, height: 240, fx: 400}\nmarker: {size_m: 0.1, id: 300}\n" + frame(""), "marker.id", "line 2");
  expectError(kBase + frame(", effects: {defocus_gradient: {}}"), "defocus_gradient.focus_m");
  expectError(kBase, "exactly one of");
  expectError("camera: [1, 2\n", "YAML syntax error");
  // Found by fuzz_scene: a value that is not UTF-8 is shown in the message, not thrown.
  expectError("camera: {width: 640, height: 480, fx: 800, distortion: [\xff\xff, 0, 0, 0, 0]}\n"
              "marker: {size_m: 0.1}\n" + frame(""),
              "camera.distortion[0]", "must be a finite number");
}

TEST(HwSimScene, LinearTrajectoryGivesTheCentresImageMotion) {
  const std::string yaml = kBase + R"(timing: {frame_period_us: 20000}
trajectory:
  kind: linear
  frame_count: 3
  exposure_us: 10000
  tvec0: [0, 0, 0.6]
  velocity_mps: [0.1, 0, 0]
  rvec0: [3.1416, 0, 0]
  defocus_r_px: 0.7
)";
  auto s = parseScene(yaml, "traj.yaml");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  ASSERT_EQ(s->frames.size(), 3u);
  // 0.1 m/s for 10 ms at 0.6 m with f = 400 px: 1e-3 m -> 0.667 px, l = half.
  for (const auto& f : s->frames) {
    EXPECT_NEAR(f.lPx, 0.5 * 400 * 1e-3 / 0.6, 1e-3);
    EXPECT_NEAR(f.thetaRad, 0.0, 1e-9);
    EXPECT_DOUBLE_EQ(f.rPx, 0.7);
  }
  EXPECT_NEAR(s->frames[1].tvec[0], 0.1 * 0.025, 1e-12);  // mid-exposure of frame 1
  EXPECT_EQ(s->frames[2].timestampNs - s->frames[0].timestampNs, 40000000);
}

TEST(HwSimScene, ExposureOffsetLengthensTheMotion) {
  const std::string yaml = kBase + R"(effects: {exposure_offset: {offset_us: 5000}}
trajectory:
  kind: circular
  frame_count: 2
  exposure_us: 10000
  centre_m: [0, 0, 0.6]
  radius_m: 0.02
  angular_speed_radps: 2.0
  rvec: [3.1416, 0, 0]
  lens: {focal_length_mm: 8, f_number: 2, focus_distance_m: 0.5, pixel_pitch_um: 20}
)";
  auto s = parseScene(yaml, "circ.yaml");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  // Chord of 2 rad/s * 15 ms on 0.02 m: 2 r sin(0.015) -> image px at 0.6 m.
  const double chord = 2 * 0.02 * std::sin(0.015);
  EXPECT_NEAR(s->frames[0].lPx, 0.5 * chord * 400 / 0.6, 2e-3);
  EXPECT_GT(s->frames[0].rPx, 0.0);
  const auto truth = truthEffects(*s, s->frames[0]);
  EXPECT_DOUBLE_EQ(truth["exposure_offset"]["offset_us"].get<double>(), 5000.0);
}

TEST(HwSimScene, SixteenBitFramesKeepUnscaledValues) {
  auto s = parseScene(R"(camera: {width: 200, height: 160, fx: 300, bit_depth: 12}
marker: {size_m: 0.1}
noise: {enabled: false, full_well_e: 4095, gain_e_per_dn: 1.0}
illumination: {paper_electrons: 3000}
frames:
  - {rvec: [3.1416, 0, 0], tvec: [0, 0, 0.5]}
)", "12bit.yaml");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  auto img = renderFrameImage(*s, s->frames[0], false);
  ASSERT_TRUE(img.hasValue()) << img.status().toString();
  EXPECT_EQ(img->type(), CV_16UC1);
  EXPECT_EQ(img->at<uint16_t>(80, 100 + 41), 3000);                           // paper in the quiet zone
  EXPECT_EQ(img->at<uint16_t>(0, 0), static_cast<uint16_t>(std::lround(3000 * 0.3 / 0.85)));  // background
}

// A large frame reports its progress while it renders (simulate shows it), and
// the image is the same as without.
TEST(HwSimScene, ARenderReportsItsProgressWithinTheFrame) {
  auto s = parseScene(R"(camera: {width: 320, height: 240, fx: 400}
marker: {size_m: 0.1}
noise: {enabled: false}
frames:
  - {r_px: 1.0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.5]}
)", "progress.yaml");
  ASSERT_TRUE(s.hasValue()) << s.status().toString();
  std::vector<double> seen;
  auto img = renderFrameImage(*s, s->frames[0], false, [&](double f) { seen.push_back(f); });
  ASSERT_TRUE(img.hasValue()) << img.status().toString();
  ASSERT_GE(seen.size(), 40u) << "about every 2 % of the rows";
  EXPECT_EQ(seen.front(), 0.0);
  EXPECT_LT(seen.back(), 1.0);
  EXPECT_GT(seen.back(), 0.9);
  for (size_t i = 1; i < seen.size(); ++i) EXPECT_GT(seen[i], seen[i - 1]);
  auto plain = renderFrameImage(*s, s->frames[0], false);
  ASSERT_TRUE(plain.hasValue());
  EXPECT_EQ(cv::norm(*img, *plain, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace blurmatch::hwsim

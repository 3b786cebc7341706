// hw_sim's bounds: a scene's rendering cost is estimated before anything is
// rendered and refused beyond the bounds (unless forced), naming the keys that
// drive it; a signal beyond what a Poisson draw or a double can take reads out
// saturated, never black and never hanging.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include <opencv2/core.hpp>

#include "hw_sim/scene.h"
#include "hw_sim/sensor.h"
#include "hw_sim/simulate.h"

namespace blurmatch::hwsim {
namespace {

std::string oneFrame(int samples, double r, double l, double sigma, const std::string& extra = "") {
  return "name: cost\ncamera: {width: 640, height: 480, fx: 800.0}\nmarker: {size_m: 0.10, id: 7}\n"
         "render: {samples_per_px: " + std::to_string(samples) + "}\n" + extra +
         "frames:\n  - {r_px: " + std::to_string(r) + ", l_px: " + std::to_string(l) +
         ", theta_rad: 0.3, rvec: [3.1416, 0, 0.2], tvec: [0, 0, 0.6], exposure_us: 8000" +
         (sigma > 0 ? ", effects: {gaussian_blur: {sigma_px: " + std::to_string(sigma) + "}}" : std::string()) + "}\n";
}

Scene parse(const std::string& yaml) {
  auto s = parseScene(yaml, "scene.yaml");
  EXPECT_TRUE(s.hasValue()) << s.status().message();
  return s.hasValue() ? *s : Scene{};
}

TEST(HwSimBounds, WideBlurAtManySamplesIsRefusedNamingItsKeys) {
  // 64 samples a pixel with r = l = 15 px: minutes of CPU for one frame.
  const Scene scene = parse(oneFrame(64, 15, 15, 0));
  auto cost = estimateSceneCost(scene);
  ASSERT_TRUE(cost.hasValue());
  EXPECT_GT(cost->worstFrameSeconds, kMaxFrameRenderSeconds);
  const Status s = checkSceneCost(scene, false);
  ASSERT_FALSE(s.isOk());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  const std::string m = s.message();
  EXPECT_NE(m.find("frames[0]"), std::string::npos) << m;
  EXPECT_NE(m.find("s of CPU"), std::string::npos) << m;
  EXPECT_NE(m.find("about "), std::string::npos) << m;
  EXPECT_NE(m.find("render.samples_per_px 64"), std::string::npos) << m;
  EXPECT_NE(m.find("r_px 15"), std::string::npos) << m;
  EXPECT_NE(m.find("--force"), std::string::npos) << m;
  EXPECT_TRUE(checkSceneCost(scene, true).isOk());
}

TEST(HwSimBounds, WideGaussianIsRefusedNamingSigma) {
  const Scene scene = parse(oneFrame(32, 0, 0, 10));
  const Status s = checkSceneCost(scene, false);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("gaussian_blur.sigma_px 10"), std::string::npos) << s.message();
}

TEST(HwSimBounds, OrdinaryScenesAreWithinAndCheap) {
  auto def = parseScene(defaultSceneYaml(), "default");
  ASSERT_TRUE(def.hasValue());
  auto cost = estimateSceneCost(*def);
  ASSERT_TRUE(cost.hasValue());
  EXPECT_TRUE(checkSceneCost(*def, false).isOk());
  EXPECT_GT(cost->seconds, 0.0);
  EXPECT_LT(cost->worstFrameSeconds, 1.0);  // 12 frames of 640x480 render in about 1 s here
  // The estimate follows the cost's drivers.
  const auto at8 = estimateSceneCost(parse(oneFrame(8, 2, 2, 0)));
  const auto at32 = estimateSceneCost(parse(oneFrame(32, 2, 2, 0)));
  const auto wide = estimateSceneCost(parse(oneFrame(8, 10, 10, 0)));
  ASSERT_TRUE(at8 && at32 && wide);
  EXPECT_GT(at32->seconds, 8 * at8->seconds);
  EXPECT_GT(wide->seconds, 2 * at8->seconds);
  EXPECT_GT(at8->worst.edgePixels, 1000);
  EXPECT_LT(at8->worst.edgePixels, at8->worst.sourcePixels);
}

TEST(HwSimBounds, ManyFramesBeyondTheSceneBoundAreRefusedNamingTheCount) {
  const Scene one = parse(oneFrame(32, 4, 4, 0));
  auto c = estimateSceneCost(one);
  ASSERT_TRUE(c.hasValue());
  ASSERT_LT(c->worstFrameSeconds, kMaxFrameRenderSeconds);
  Scene many = one;
  const int n = static_cast<int>(kMaxSceneRenderSeconds / c->worstFrameSeconds) + 2;
  for (int i = 1; i < n; ++i) {
    FrameSpec f = one.frames[0];
    f.index = i;
    many.frames.push_back(f);
  }
  const Status s = checkSceneCost(many, false);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find(std::to_string(n) + " frames"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("frame_count"), std::string::npos) << s.message();
  EXPECT_TRUE(checkSceneCost(many, true).isOk());
}

SensorModel noisy8() {
  SensorModel m;
  m.bitDepth = 8;
  m.fullWellE = 10000;
  m.readNoiseE = 5;
  return m;
}

TEST(HwSimBounds, MeanBeyondAPoissonDrawReadsOutSaturated) {
  // 1e25 e-: beyond LLONG_MAX, which std::poisson_distribution<long long> never returns from.
  for (double mean : {2e4, 1e12, 1e25, 1e300}) {
    const cv::Mat e(8, 8, CV_64FC1, cv::Scalar(mean));
    ReadOutNotes notes;
    const cv::Mat out = readOut(e, noisy8(), {}, 3, &notes);
    double lo, hi;
    cv::minMaxLoc(out, &lo, &hi);
    EXPECT_GE(lo, 254) << "mean " << mean;
    EXPECT_EQ(notes.nonFinite, 0);
    EXPECT_EQ(notes.farBeyondFullWell, 64) << "mean " << mean;
  }
}

TEST(HwSimBounds, NonFiniteSignalSaturatesAndIsCounted) {
  cv::Mat e(4, 4, CV_64FC1, cv::Scalar(std::numeric_limits<double>::infinity()));
  e.at<double>(0, 0) = std::numeric_limits<double>::quiet_NaN();
  for (bool noise : {true, false}) {
    SensorModel m = noisy8();
    m.noise = noise;
    ReadOutNotes notes;
    const cv::Mat out = readOut(e, m, {}, 3, &notes);
    double lo, hi;
    cv::minMaxLoc(out, &lo, &hi);
    EXPECT_GE(lo, 254) << "a NaN or infinite signal read out as " << lo;
    EXPECT_EQ(notes.nonFinite, 16);
  }
  // 0 x inf (an ink of albedo 0 at an infinite exposure) is not black either.
  const cv::Mat albedo(2, 2, CV_64FC1, cv::Scalar(0.0));
  const cv::Mat el = meanElectrons(albedo, std::numeric_limits<double>::infinity(), {});
  EXPECT_TRUE(std::isnan(el.at<double>(0, 0)));
}

std::string exposureScene(const std::string& illumination, const std::string& noise = "") {
  return "name: bright\ncamera: {width: 96, height: 80, fx: 120.0}\nmarker: {size_m: 0.10, id: 7}\n"
         "illumination: " + illumination + "\n" + noise +
         "frames:\n  - {r_px: 1, l_px: 0, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 1000000}\n";
}

TEST(HwSimBounds, TinyReferenceExposureGivesASaturatedFrame) {
  // Used to hang in the Poisson draw: a paper mean of 6e19 e-, beyond LLONG_MAX.
  const Scene scene = parse(exposureScene("{reference_exposure_us: 1e-10}"));
  auto img = renderFrameImage(scene, scene.frames[0], true);
  ASSERT_TRUE(img.hasValue()) << img.status().message();
  double lo, hi;
  cv::minMaxLoc(*img, &lo, &hi);
  EXPECT_GE(lo, 254);
}

TEST(HwSimBounds, OverexposureBeyondADoubleIsSaturatedNotBlack) {
  // paper_electrons 1e8 x 1e6 us / 1e-300 us is beyond a double (used to read out black with noise).
  const Scene scene = parse(exposureScene("{paper_electrons: 1e8, reference_exposure_us: 1e-300}",
                                          "noise: {full_well_e: 1e7}\n"));
  for (bool noise : {true, false}) {
    auto img = renderFrameImage(scene, scene.frames[0], noise);
    ASSERT_TRUE(img.hasValue()) << img.status().message();
    double lo, hi;
    cv::minMaxLoc(*img, &lo, &hi);
    EXPECT_GE(lo, 254) << "noise " << noise;
  }
}

}  // namespace
}  // namespace blurmatch::hwsim

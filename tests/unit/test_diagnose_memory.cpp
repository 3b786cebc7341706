// diagnose's memory does not follow the session's length beyond the fit's own
// pixels: images are loaded frame by frame and let go, and of the residuals only
// the worst profiles and images are kept (the report shows a few).
#include <gtest/gtest.h>

#include <atomic>

#include "estimation/diagnose/diagnose.h"
#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::estimation::diagnose {
namespace {

constexpr const char* kScene = R"(name: memory
camera: {width: 320, height: 240, fx: 420.0}
marker: {size_m: 0.10, id: 21}
timing: {frame_period_us: 50000}
trajectory:
  kind: circular
  frame_count: 24
  exposure_us: 8000
  centre_m: [0.0, 0.0, 0.5]
  radius_m: 0.02
  angular_speed_radps: 2.0
  rvec: [3.1416, 0, 0]
  defocus_r_px: 1.0
)";

TEST(DiagnoseMemory, ImagesLoadedLazilyAndResidualsBounded) {
  auto scene = hwsim::parseScene(kScene, "memory scene");
  ASSERT_TRUE(scene.hasValue()) << scene.status().message();
  InputSession in;
  const auto& c = scene->camera;
  in.camera = CameraModel{c.fx, c.fy, c.cx, c.cy, c.distortion};
  in.width = c.width, in.height = c.height, in.bitDepth = 8;
  in.markerSizeM = scene->marker.sizeM;
  for (const auto& f : scene->frames) in.frames.push_back({f.index, cv::Mat(), f.exposureUs, f.timestampNs});
  std::atomic<int> loads{0};
  in.loadImage = [&](size_t i) -> Expected<cv::Mat> {
    ++loads;
    if (i == 5) return invalidArgument("frame 5 unreadable on purpose");
    return hwsim::renderFrameImage(*scene, scene->frames[i], true);
  };
  DiagnoseOptions opt;
  opt.candidates = false;
  auto r = diagnoseSession(in, opt);
  ASSERT_TRUE(r.hasValue()) << r.status().message();
  EXPECT_EQ(loads.load(), 24);  // each frame once
  ASSERT_EQ(r->frames.size(), 24u);
  EXPECT_EQ(r->frames[5].status, "unreadable");
  EXPECT_NE(r->frames[5].message.find("on purpose"), std::string::npos);
  int fitted = 0;
  for (const auto& f : r->frames) fitted += f.status == "ok";
  ASSERT_GT(fitted, static_cast<int>(kKeptResidualImages));
  // One (empty) entry per fitted frame: the count is kept, the pixels are not.
  ASSERT_EQ(r->fit.residualsDn.size(), static_cast<size_t>(fitted));
  for (const auto& v : r->fit.residualsDn) EXPECT_TRUE(v.empty());
  for (const auto& v : r->fit.predictedDn) EXPECT_TRUE(v.empty());
  EXPECT_TRUE(r->fit.grams.empty());
  // The worst few of the residuals, worst first.
  EXPECT_EQ(r->analysis.images.size(), kKeptResidualImages);
  EXPECT_EQ(r->analysis.profiles.size(), kKeptProfiles);
  for (size_t k = 1; k < r->analysis.profiles.size(); ++k)
    EXPECT_GE(r->analysis.profiles[k - 1].chi2PerPixel, r->analysis.profiles[k].chi2PerPixel);
  EXPECT_GT(r->fit.chi2Dof, 0.5);
  EXPECT_LT(r->fit.chi2Dof, 2.0);
}

}  // namespace
}  // namespace blurmatch::estimation::diagnose

// The estimator through a distorting lens: the undistortion table
// and its Jacobian, and a calibrated lens on a hw_sim frame (hw_sim bends the
// rays with its own copy of OpenCV's model and blurs on the sensor), where the
// sides must be fitted in undistorted geometry for the pose to be right.
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "estimation/estimator.h"
#include "estimation/lens.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

constexpr double kSizeM = 0.1;
const std::array<double, 5> kLens{-0.25, 0.05, 0.0005, -0.0003, 0.0};

CameraModel camera(const std::array<double, 5>& d = kLens) { return CameraModel{800, 790, 321.3, 238.6, d}; }

TEST(Lens, TheTableInvertsOpenCvsModel) {
  const CameraModel c = camera();
  LensUndistortion lens(c, 640, 480);
  const cv::Matx33d k(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> ux(0, 639), uy(0, 479);
  for (int i = 0; i < 200; ++i) {
    const int x = ux(rng), y = uy(rng);
    const cv::Point2d u = lens.at(x, y);
    ASSERT_TRUE(std::isfinite(u.x));
    // OpenCV's own projection of the undistorted ray lands on the pixel.
    std::vector<cv::Point3d> ray{{(u.x - c.cx) / c.fx, (u.y - c.cy) / c.fy, 1.0}};
    std::vector<cv::Point2d> back;
    cv::projectPoints(ray, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, std::vector<double>(kLens.begin(), kLens.end()),
                      back);
    EXPECT_NEAR(back[0].x, x, 1e-4);
    EXPECT_NEAR(back[0].y, y, 1e-4);
    const cv::Point2d p = lens.distort(u);
    EXPECT_NEAR(p.x, x, 1e-4);
    cv::Point2d again;
    ASSERT_TRUE(lens.undistort({x + 0.3, y - 0.2}, again));
    const cv::Point2d there = lens.distort(again);
    EXPECT_NEAR(there.x, x + 0.3, 1e-9);
    EXPECT_NEAR(there.y, y - 0.2, 1e-9);
  }
}

TEST(Lens, SensorScaleIsTheDistanceInSensorPixels) {
  LensUndistortion lens(camera(), 640, 480);
  // An undistorted line n . u = c through u0; a sensor point moved by eps along
  // the sensor normal changes n . U by eps / scale.
  for (const cv::Point2d u0 : {cv::Point2d(60, 50), cv::Point2d(320, 240), cv::Point2d(600, 420)}) {
    for (double a : {0.0, 0.7, 2.0}) {
      const cv::Point2d n(std::cos(a), std::sin(a));
      double phi = 0;
      const double scale = lens.sensorScale(u0, n, &phi);
      const cv::Point2d p0 = lens.distort(u0), m(std::cos(phi), std::sin(phi));
      const double eps = 1e-3;
      cv::Point2d up, um;
      ASSERT_TRUE(lens.undistort(p0 + eps * m, up));
      ASSERT_TRUE(lens.undistort(p0 - eps * m, um));
      EXPECT_NEAR((n.dot(up) - n.dot(um)) / (2 * eps), 1.0 / scale, 1e-6);
      // Along the sensor edge (perpendicular to m), n . U does not change.
      const cv::Point2d t(-m.y, m.x);
      ASSERT_TRUE(lens.undistort(p0 + eps * t, up));
      ASSERT_TRUE(lens.undistort(p0 - eps * t, um));
      EXPECT_NEAR((n.dot(up) - n.dot(um)) / (2 * eps), 0.0, 1e-6);
    }
  }
}

TEST(Lens, AFoldingModelIsMarkedAndNoLensIsNull) {
  LensUndistortion folded(camera({-1.5, 0, 0, 0, 0}), 640, 480);
  EXPECT_TRUE(std::isfinite(folded.at(320, 240).x));
  EXPECT_FALSE(std::isfinite(folded.at(0, 0).x)) << "beyond the fold there is no unique inverse";
  EXPECT_EQ(lensFor(camera({0, 0, 0, 0, 0}), 640, 480), nullptr);
  const auto a = lensFor(camera(), 640, 480), b = lensFor(camera(), 640, 480);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a.get(), b.get()) << "built once and shared";
  EXPECT_NE(lensFor(camera(), 320, 240).get(), a.get());
}

// A hw_sim frame through the lens, the marker towards a corner where the lens
// moves it by pixels and bends its sides.
struct Shot {
  std::array<double, 3> rvec, tvec;
  double r, l, theta;
};

cv::Mat render(const Shot& s, uint64_t seed) {
  const CameraModel c = camera();
  hwsim::PinholeCamera cam;
  cam.width = 640;
  cam.height = 480;
  cam.fx = c.fx, cam.fy = c.fy, cam.cx = c.cx, cam.cy = c.cy;
  cam.distortion = c.distortion;
  hwsim::MarkerLook look;
  look.id = 7;
  look.sizeM = kSizeM;
  hwsim::OpticalFrame frame;
  frame.rvec = s.rvec;
  frame.tvec = s.tvec;
  frame.psf.rPx = s.r;
  frame.psf.lPx = s.l;
  frame.psf.thetaRad = s.theta;
  auto optical = hwsim::renderOptical(cam, look, frame);
  EXPECT_TRUE(optical.hasValue()) << optical.status().toString();
  if (!optical) return {};
  const cv::Mat electrons = hwsim::meanElectrons(*optical, 6000 / look.paperAlbedo, {});
  return hwsim::readOut(electrons, hwsim::SensorModel{}, {}, seed);
}

TEST(EstimateThroughLens, SidesFittedInUndistortedGeometryGiveTheDistance) {
  const std::vector<Shot> shots = {{{3.1416, 0, 0.1}, {-0.11, -0.07, 0.65}, 1.0, 0.8, 2.5},
                                   {{3.0, 0.2, 0.3}, {0.11, -0.07, 0.65}, 2.0, 1.0, 0.6},
                                   {{3.1, -0.2, 0.0}, {0.10, 0.07, 0.66}, 1.5, 2.0, 1.2}};
  const CameraModel c = camera();
  const cv::Matx33d k(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  uint64_t seed = 40;
  for (const Shot& s : shots) {
    const cv::Mat img = render(s, seed++);
    EstimatorOptions opt;
    opt.expectedId = 7;
    const FrameEstimate e = estimateFrame(img, &c, kSizeM, opt);
    ASSERT_EQ(e.status, "ok") << e.message;
    EXPECT_NEAR(e.psf.rPx, s.r, 0.06);
    EXPECT_NEAR(e.psf.lPx, s.l, 0.08);
    ASSERT_TRUE(e.pose);
    const double truth = std::hypot(s.tvec[0], s.tvec[1], s.tvec[2]);
    const double got = std::hypot(e.pose->tvec[0], e.pose->tvec[1], e.pose->tvec[2]);
    EXPECT_LT(std::abs(got - truth) / truth, 2e-4) << "distance " << got << " m against " << truth;
    // The corners are the sensor's: the true corners projected through the lens.
    std::vector<cv::Point3d> obj;
    for (const auto& q : marker::cornersUnit()) obj.emplace_back(q.x * kSizeM, q.y * kSizeM, 0);
    std::vector<cv::Point2d> img2;
    cv::projectPoints(obj, cv::Vec3d(s.rvec.data()), cv::Vec3d(s.tvec.data()), k,
                      std::vector<double>(kLens.begin(), kLens.end()), img2);
    for (int i = 0; i < 4; ++i) EXPECT_LT(cv::norm(e.corners[i] - img2[i]), 0.05) << "corner " << i;
  }
}

}  // namespace
}  // namespace blurmatch::estimation

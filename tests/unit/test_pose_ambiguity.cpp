// The planar pose ambiguity: IPPE's two solutions, the
// chosen one's and the other's reprojection errors, and `ambiguous` set only
// when the other fits within the corners' noise and is a different rotation.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "estimation/corners.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

// Corners of a marker of side `sizeM` at `rvec`, `tvec`, seen by a pinhole of
// focal `f` in a 1024x768 frame, with a corner covariance of `sdPx` per coordinate.
CornerFit cornersOf(const cv::Vec3d& rvec, const cv::Vec3d& tvec, double sizeM, double f, double sdPx,
                    CameraModel& camera) {
  camera = CameraModel{f, f, 511.5, 383.5, {}};
  std::vector<cv::Point3d> object;
  for (const auto& c : marker::cornersUnit()) object.emplace_back(c.x * sizeM, c.y * sizeM, 0.0);
  std::vector<cv::Point2d> image;
  const cv::Matx33d k(f, 0, 511.5, 0, f, 383.5, 0, 0, 1);
  cv::projectPoints(object, rvec, tvec, k, cv::noArray(), image);
  CornerFit fit;
  fit.ok = true;
  for (int i = 0; i < 4; ++i) fit.cornersPx[static_cast<size_t>(i)] = image[static_cast<size_t>(i)];
  fit.cov = cv::Matx<double, 8, 8>::eye() * (sdPx * sdPx);
  fit.covValid = true;
  return fit;
}

TEST(PoseAmbiguity, ALargeTiltedMarkerHasOnePose) {
  CameraModel camera;
  const auto fit = cornersOf({3.0, 0.4, 0.0}, {0.0, 0.0, 0.6}, 0.1, 1100, 0.01, camera);
  auto pose = solvePose(fit, camera, 0.1);
  ASSERT_TRUE(pose);
  EXPECT_FALSE(pose->ambiguous);
  EXPECT_LT(pose->reprojectionRmsPx, 1e-6);
  if (pose->alternative) EXPECT_GT(pose->alternative->reprojectionRmsPx, 0.1);
  EXPECT_LT(pose->ambiguityRatio, 0.01);
}

TEST(PoseAmbiguity, ASmallFarMarkerWithNoisyCornersIsAmbiguous) {
  // 40 px across at 2.75 m, tilted 0.2 rad: the flipped pose misses the corners by
  // 0.14 px. With corners known to 0.2 px that is within their noise; to 0.05 px it
  // is not.
  CameraModel camera;
  const auto noisy = cornersOf({3.1416 - 0.2, 0.0, 0.0}, {0.0, 0.0, 2.75}, 0.1, 1100, 0.2, camera);
  auto pose = solvePose(noisy, camera, 0.1);
  ASSERT_TRUE(pose);
  ASSERT_TRUE(pose->alternative) << "IPPE gives the flipped pose";
  EXPECT_NEAR(pose->alternative->rotationDifferenceRad, 0.39, 0.02);
  EXPECT_NEAR(pose->alternative->reprojectionRmsPx, 0.14, 0.01);
  EXPECT_TRUE(pose->ambiguous);
  const auto sharp = cornersOf({3.1416 - 0.2, 0.0, 0.0}, {0.0, 0.0, 2.75}, 0.1, 1100, 0.05, camera);
  auto sure = solvePose(sharp, camera, 0.1);
  ASSERT_TRUE(sure && sure->alternative);
  EXPECT_FALSE(sure->ambiguous) << "chi-square of the flip " << 8 * 0.14 * 0.14 / 0.0025;
  // Nearly frontal: both solutions refine into one pose, which the covariance covers.
  const auto frontal = cornersOf({3.1416 - 0.02, 0.0, 0.0}, {0.0, 0.0, 1.5}, 0.1, 1100, 0.2, camera);
  auto one = solvePose(frontal, camera, 0.1);
  ASSERT_TRUE(one);
  EXPECT_FALSE(one->alternative);
  EXPECT_FALSE(one->ambiguous);
  EXPECT_EQ(one->ambiguityRatio, 0.0);
}

}  // namespace
}  // namespace blurmatch::estimation

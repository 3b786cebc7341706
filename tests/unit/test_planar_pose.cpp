// The closed-form planar pose (estimation/planar_pose.h) against OpenCV's:
// IPPE's two solutions as cv::solvePnPGeneric(SOLVEPNP_IPPE_SQUARE) gives them,
// and the rotation's vector as cv::Rodrigues gives it, on random poses (fixed seed).
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "estimation/planar_pose.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

cv::Matx33d rodrigues(const cv::Vec3d& r) {
  cv::Matx33d m;
  cv::Rodrigues(r, m);
  return m;
}

double maxDifference(const cv::Matx33d& a, const cv::Matx33d& b) {
  double d = 0;
  for (int i = 0; i < 9; ++i) d = std::max(d, std::abs(a.val[i] - b.val[i]));
  return d;
}

TEST(PlanarPose, BothSolutionsAreOpenCvsIppeSquare) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> tilt(-1.2, 1.2), spin(-std::numbers::pi, std::numbers::pi), shift(-0.15, 0.15),
      depth(0.3, 3.0), noise(-0.002, 0.002);
  const cv::Matx33d k(1100, 0, 511.5, 0, 1100, 383.5, 0, 0, 1);
  const double size = 0.1;
  std::vector<cv::Point3d> object;
  std::array<cv::Point2d, 4> model;
  const auto unit = marker::cornersUnit();
  for (int i = 0; i < 4; ++i) {
    object.emplace_back(unit[i].x * size, unit[i].y * size, 0.0);
    model[i] = {unit[i].x * size, unit[i].y * size};
  }
  int compared = 0;
  for (int trial = 0; trial < 200; ++trial) {
    // A marker facing the camera (its normal towards it), tilted and spun.
    const cv::Matx33d r = rodrigues({tilt(rng), tilt(rng), 0.0}) * rodrigues({0.0, 0.0, spin(rng)}) *
                          rodrigues({std::numbers::pi, 0.0, 0.0});
    const cv::Vec3d t(shift(rng), shift(rng), depth(rng));
    cv::Vec3d rvec;
    cv::Rodrigues(r, rvec);
    std::vector<cv::Point2d> image;
    cv::projectPoints(object, rvec, t, k, cv::noArray(), image);
    std::array<cv::Point2d, 4> normalized;
    for (int i = 0; i < 4; ++i) {
      image[i] += cv::Point2d(noise(rng), noise(rng)) * 100.0;  // up to 0.2 px
      normalized[i] = {(image[i].x - k(0, 2)) / k(0, 0), (image[i].y - k(1, 2)) / k(1, 1)};
    }
    std::vector<cv::Mat> rvecs, tvecs;
    ASSERT_EQ(cv::solvePnPGeneric(object, image, k, cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE), 2);
    const auto ours = planarPoses(model, normalized);
    ASSERT_EQ(ours.size(), 2u) << "trial " << trial;
    for (const auto& cv : {0, 1}) {
      const cv::Matx33d theirs = rodrigues(cv::Vec3d(rvecs[cv]));
      const cv::Vec3d theirT(tvecs[cv]);
      // the same pose among ours (the order may differ)
      double best = 1e9, bestT = 1e9;
      for (const auto& p : ours) {
        const double d = maxDifference(p.rotation, theirs);
        if (d < best) best = d, bestT = cv::norm(p.translation - theirT) / cv::norm(theirT);
      }
      EXPECT_LT(best, 1e-9) << "trial " << trial << ", OpenCV's solution " << cv;
      EXPECT_LT(bestT, 1e-9) << "trial " << trial << ", OpenCV's solution " << cv;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 400);
}

TEST(PlanarPose, DegenerateCornersGiveNoPose) {
  const std::array<cv::Point2d, 4> model{{{-0.05, 0.05}, {0.05, 0.05}, {0.05, -0.05}, {-0.05, -0.05}}};
  const std::array<cv::Point2d, 4> collinear{{{0.0, 0.0}, {0.1, 0.0}, {0.2, 0.0}, {0.3, 0.0}}};
  EXPECT_TRUE(planarPoses(model, collinear).empty());
  const std::array<cv::Point2d, 4> notANumber{{{NAN, 0.0}, {0.1, 0.0}, {0.1, 0.1}, {0.0, 0.1}}};
  EXPECT_TRUE(planarPoses(model, notANumber).empty());
}

TEST(PlanarPose, RotationVectorsAreRodrigues) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> component(-1.0, 1.0);
  std::vector<double> angles{0.0, 1e-12, 1e-6, 1e-3, 0.5, 1.5, 2.5, 2.8, std::numbers::pi - 1e-3,
                             std::numbers::pi - 1e-7, std::numbers::pi};
  for (double angle : angles) {
    for (int trial = 0; trial < 20; ++trial) {
      cv::Vec3d axis(component(rng), component(rng), component(rng));
      axis *= 1.0 / cv::norm(axis);
      const cv::Vec3d w = axis * angle;
      const cv::Matx33d ours = rotationFromVector(w);
      EXPECT_LT(maxDifference(ours, rodrigues(w)), 1e-14) << "angle " << angle;
      const cv::Vec3d back = vectorFromRotation(ours);
      // The same rotation, and at pi either sign of the axis.
      EXPECT_LT(maxDifference(rotationFromVector(back), ours), 1e-12) << "angle " << angle;
      EXPECT_NEAR(cv::norm(back), angle, 1e-9) << "angle " << angle;
      if (angle < std::numbers::pi - 1e-6) EXPECT_LT(cv::norm(back - w), 1e-9) << "angle " << angle;
      else EXPECT_LT(std::min(cv::norm(back - w), cv::norm(back + w)), 1e-6) << "angle " << angle;
      // cv::Rodrigues's vector where it is exact: it gives 0 under 1e-5 rad,
      // and near pi it is good to 1e-8.
      if (angle < 1e-4 || angle > std::numbers::pi - 1e-6) continue;
      cv::Vec3d theirs;
      cv::Rodrigues(ours, theirs);
      EXPECT_LT(cv::norm(back - theirs), 1e-9) << "angle " << angle;
    }
  }
  // The angle between two rotations, down to where cv::Rodrigues reads 0.
  const cv::Matx33d a = rotationFromVector({0.3, -0.2, 0.1});
  for (double angle : {1e-9, 1e-5, 0.3, 3.0, std::numbers::pi - 1e-6})
    EXPECT_NEAR(rotationAngleBetween(a, a * rotationFromVector({0.0, 0.6 * angle, 0.8 * angle})), angle, 1e-12 + 1e-9 * angle)
        << "angle " << angle;
}

}  // namespace
}  // namespace blurmatch::estimation

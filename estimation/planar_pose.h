// The pose of a plane from four points, in closed form: both solutions of
// Infinitesimal Plane-based Pose Estimation (IPPE; Collins and Bartoli, "Infinitesimal
// Plane-Based Pose Estimation", IJCV 109(3), 2014), and the rotations'
// exponential and logarithm. What cv::solvePnPGeneric(SOLVEPNP_IPPE_SQUARE) and
// cv::Rodrigues give, without their per-call matrices: for four points they took
// a twentieth of the estimator's time.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace blurmatch::estimation {

struct PlanarPose {
  cv::Matx33d rotation;  // the plane's points (x, y, 0) to the camera: rotation * X + translation
  cv::Vec3d translation;
};

// The two poses that IPPE finds for the plane's points `model` ((x, y) on z = 0,
// any units; not collinear) seen at `normalized` (pinhole coordinates: (u - cx) /
// fx, (v - cy) / fy, undistorted). IPPE solves exactly for the homography's
// first-order behaviour at the points' centroid, where a plane seen in
// perspective has two rotations, one either side of the line of sight; each
// gets its translation by least squares over the points. Unordered; empty
// where the points are degenerate (a homography or rotation not finite).
std::vector<PlanarPose> planarPoses(const std::array<cv::Point2d, 4>& model, const std::array<cv::Point2d, 4>& normalized);

// exp([w]x): the rotation by |w| about w (Rodrigues' formula).
cv::Matx33d rotationFromVector(const cv::Vec3d& w);
// Its inverse, with |w| in [0, pi]; at pi the axis' sign is the one whose
// largest component is positive. `r` must be a rotation (orthonormal, det 1).
cv::Vec3d vectorFromRotation(const cv::Matx33d& r);
// The angle of the rotation a^T b (rad, 0..pi).
double rotationAngleBetween(const cv::Matx33d& a, const cv::Matx33d& b);

}  // namespace blurmatch::estimation

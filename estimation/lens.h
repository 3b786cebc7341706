// The lens's distortion inside the estimator: edges and sides are
// fitted in undistorted geometry, where the marker's sides are straight and its
// circle a conic, while the blur stays what the sensor sees.
//
// The blur acts on the sensor, after the lens has bent the image (hw_sim renders
// it so, and so does a real camera), so a pixel's signed distance to an edge is
// measured in sensor pixels: for the edge n . u = c in undistorted coordinates u
// (the ideal pinhole camera with the same intrinsics, in pixels), a sensor pixel
// p is at (n . U(p) - c) / |J(p)^T n| from it, J = dU/dp, to first order in the
// distance (the distorted edge's curvature adds well under 1e-3 px over a band).
//
//   auto lens = lensFor(camera, image.cols, image.rows);  // null: no distortion
//   cv::Point2d u = lens->at(x, y);        // pixel centre (x, y), undistorted px
//   cv::Point2d p = lens->distort(u);      // and back
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "estimation/camera_model.h"

namespace blurmatch::estimation {

// True when any of the camera's five distortion coefficients is not 0.
bool hasDistortion(const CameraModel& camera);

class LensUndistortion {
 public:
  // Tabulates every pixel centre of a width x height image (Newton's method on
  // OpenCV's model to 1e-12 px). A pixel where the model folds (no unique
  // inverse) is marked invalid.
  LensUndistortion(const CameraModel& camera, int width, int height);

  const CameraModel& camera() const { return camera_; }
  int width() const { return width_; }
  int height() const { return height_; }

  // Undistorted pixel coordinates of the centre of pixel (x, y), which must be
  // inside the image; NaN where the model could not be inverted.
  cv::Point2d at(int x, int y) const {
    const cv::Point2f& o = offset_[static_cast<size_t>(y) * width_ + x];
    return {x + static_cast<double>(o.x), y + static_cast<double>(o.y)};
  }
  // Undistorted -> sensor pixel coordinates (OpenCV's model), any point.
  cv::Point2d distort(cv::Point2d undistortedPx) const;
  // Sensor -> undistorted pixel coordinates, any point; false where Newton's
  // method does not converge.
  bool undistort(cv::Point2d sensorPx, cv::Point2d& undistortedPx) const;
  // d(undistorted) / d(sensor) at the undistorted point u (pixel units).
  cv::Matx22d undistortJacobian(cv::Point2d undistortedPx) const;
  // The factor that turns a distance along the undistorted unit normal n at u
  // into sensor pixels (1 / |J^T n|), and the sensor normal's angle.
  double sensorScale(cv::Point2d undistortedPx, cv::Point2d normal, double* sensorNormalRad = nullptr) const;

 private:
  CameraModel camera_;
  int width_ = 0, height_ = 0;
  std::vector<cv::Point2f> offset_;  // undistorted - sensor, per pixel (small: float is 1e-5 px)
};

// The table for this camera and image size, built once and shared (a small
// cache of the last few; thread-safe). Null when the camera has no distortion.
std::shared_ptr<const LensUndistortion> lensFor(const CameraModel& camera, int width, int height);

}  // namespace blurmatch::estimation

// The pinhole camera with OpenCV's distortion model (k1, k2, p1, p2, k3), as
// hw_sim renders through it. Pixel centres are at integer coordinates.
#pragma once

#include <array>

namespace blurmatch::hwsim {

struct Vec2 {
  double x = 0, y = 0;
};

struct PinholeCamera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  // OpenCV order: k1, k2, p1, p2, k3

  bool hasDistortion() const;

  // Undistorted normalized coordinates -> distorted normalized (OpenCV's model).
  Vec2 distort(Vec2 undistorted) const;
  // Distorted normalized -> undistorted normalized, by Newton's method on the
  // forward model to 1e-12 (|step|), starting from `guess` (the distorted point
  // when none). Returns false (and the last iterate) if it did not converge in
  // 50 iterations, which happens only far outside the model's valid range.
  bool undistort(Vec2 distorted, Vec2& undistorted, const Vec2* guess = nullptr) const;
  // d(distorted)/d(undistorted) at `undistorted`, row-major 2x2.
  std::array<double, 4> distortJacobian(Vec2 undistorted) const;

  // Camera-frame point -> pixel; false if the point is not in front (z <= 0).
  bool project(const std::array<double, 3>& pointCam, Vec2& pixel) const;
  // Pixel -> undistorted normalized coordinates (the ray (x, y, 1)).
  bool pixelToNormalized(Vec2 pixel, Vec2& normalized, const Vec2* guess = nullptr) const;
};

}  // namespace blurmatch::hwsim

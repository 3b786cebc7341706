// The pinhole camera the estimator needs for a pose: intrinsics in pixels
// (pixel centres at integer coordinates, session-format.md) and OpenCV's
// distortion (k1, k2, p1, p2, k3). Kept here rather than taken from session/ so
// that estimation depends on no file format.
#pragma once

#include <array>

namespace blurmatch::estimation {

struct CameraModel {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  // all zeros: none
};

}  // namespace blurmatch::estimation

// OpenCV's lens distortion (k1, k2, p1, p2, k3) on normalised coordinates: the
// one formula that estimation/ and render/ share. (hw_sim has its own copy by
// design: its truth shares no code with the estimator.)
#pragma once

#include <array>
#include <cmath>

namespace blurmatch::lens {

struct Point {
  double x = 0, y = 0;
};

// Undistorted -> distorted normalised coordinates.
inline Point distort(const std::array<double, 5>& k, Point p) {
  const double r2 = p.x * p.x + p.y * p.y;
  const double radial = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  return {p.x * radial + 2.0 * k[2] * p.x * p.y + k[3] * (r2 + 2.0 * p.x * p.x),
          p.y * radial + k[2] * (r2 + 2.0 * p.y * p.y) + 2.0 * k[3] * p.x * p.y};
}

// d(distorted) / d(undistorted) at p, row-major (xx, xy, yx, yy).
inline std::array<double, 4> distortJacobian(const std::array<double, 5>& k, Point p) {
  const double x = p.x, y = p.y, r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  const double dRadial = k[0] + r2 * (2.0 * k[1] + 3.0 * k[4] * r2);  // d radial / d r2
  const double cross = 2.0 * x * y * dRadial + 2.0 * k[2] * x + 2.0 * k[3] * y;
  return {radial + 2.0 * x * x * dRadial + 2.0 * k[2] * y + 6.0 * k[3] * x, cross, cross,
          radial + 2.0 * y * y * dRadial + 6.0 * k[2] * y + 2.0 * k[3] * x};
}

// Distorted -> undistorted by Newton's method from `x` (the answer on return).
// False where it does not settle or the model folds (the Jacobian's
// determinant not positive): no unique inverse there.
inline bool undistort(const std::array<double, 5>& k, Point d, Point& x) {
  for (int it = 0; it < 30; ++it) {
    const Point f = distort(k, x);
    const double ex = f.x - d.x, ey = f.y - d.y;
    const auto j = distortJacobian(k, x);
    const double det = j[0] * j[3] - j[1] * j[2];
    if (!(det > 1e-6)) return false;
    const double sx = (j[3] * ex - j[1] * ey) / det, sy = (-j[2] * ex + j[0] * ey) / det;
    x.x -= sx;
    x.y -= sy;
    if (std::abs(sx) + std::abs(sy) < 1e-15) return std::isfinite(x.x) && std::isfinite(x.y);
  }
  // Settled to rounding without a step under 1e-15: accept a residual of 1e-12
  // (1e-9 px at a focal length of 1000 px).
  const Point f = distort(k, x);
  return std::abs(f.x - d.x) + std::abs(f.y - d.y) < 1e-12;
}

inline bool any(const std::array<double, 5>& k) {
  for (double c : k)
    if (c != 0.0) return true;
  return false;
}

}  // namespace blurmatch::lens

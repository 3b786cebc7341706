#include "hw_sim/camera_model.h"

#include <cmath>

namespace blurmatch::hwsim {

bool PinholeCamera::hasDistortion() const {
  for (double d : distortion)
    if (d != 0.0) return true;
  return false;
}

Vec2 PinholeCamera::distort(Vec2 p) const {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3], k3 = distortion[4];
  const double r2 = p.x * p.x + p.y * p.y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {p.x * radial + 2.0 * p1 * p.x * p.y + p2 * (r2 + 2.0 * p.x * p.x),
          p.y * radial + p1 * (r2 + 2.0 * p.y * p.y) + 2.0 * p2 * p.x * p.y};
}

std::array<double, 4> PinholeCamera::distortJacobian(Vec2 p) const {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3], k3 = distortion[4];
  const double x = p.x, y = p.y;
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dRadialDr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
  // d(r2)/dx = 2x, d(r2)/dy = 2y
  const double dxx = radial + x * dRadialDr2 * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;
  const double dxy = x * dRadialDr2 * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
  const double dyx = y * dRadialDr2 * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
  const double dyy = radial + y * dRadialDr2 * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;
  return {dxx, dxy, dyx, dyy};
}

bool PinholeCamera::undistort(Vec2 d, Vec2& u, const Vec2* guess) const {
  if (!hasDistortion()) {
    u = d;
    return true;
  }
  Vec2 x = guess ? *guess : d;
  for (int it = 0; it < 50; ++it) {
    const Vec2 f = distort(x);
    const double ex = f.x - d.x, ey = f.y - d.y;
    const auto j = distortJacobian(x);
    const double det = j[0] * j[3] - j[1] * j[2];
    if (!(std::abs(det) > 1e-300)) break;
    const double sx = (j[3] * ex - j[1] * ey) / det;
    const double sy = (-j[2] * ex + j[0] * ey) / det;
    x.x -= sx;
    x.y -= sy;
    if (std::abs(sx) + std::abs(sy) < 1e-12) {
      u = x;
      return true;
    }
  }
  u = x;
  return false;
}

bool PinholeCamera::project(const std::array<double, 3>& pc, Vec2& pixel) const {
  if (!(pc[2] > 0.0)) return false;
  const Vec2 d = distort({pc[0] / pc[2], pc[1] / pc[2]});
  pixel = {fx * d.x + cx, fy * d.y + cy};
  return true;
}

bool PinholeCamera::pixelToNormalized(Vec2 pixel, Vec2& normalized, const Vec2* guess) const {
  return undistort({(pixel.x - cx) / fx, (pixel.y - cy) / fy}, normalized, guess);
}

}  // namespace blurmatch::hwsim

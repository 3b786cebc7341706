#include "estimation/marker_geometry.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "estimation/detect.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {

Obstacles::Circle imageCircle(const cv::Matx33d& h, double x, double y, double radius) {
  Obstacles::Circle c;
  c.centre = applyHomography(h, x, y);
  double dMin = 1e300, dMax = 0, sum = 0;
  constexpr int kN = 16;
  for (int i = 0; i < kN; ++i) {
    const double a = 2 * std::numbers::pi * i / kN;
    const cv::Point2d p = applyHomography(h, x + radius * std::cos(a), y + radius * std::sin(a));
    const double d = std::hypot(p.x - c.centre.x, p.y - c.centre.y);
    dMin = std::min(dMin, d);
    dMax = std::max(dMax, d);
    sum += d;
  }
  c.radiusPx = sum / kN;
  c.slackPx = 0.5 * (dMax - dMin) + 0.02 * c.radiusPx;
  return c;
}

double pixelsPerUnit(const cv::Matx33d& h, double x, double y) {
  const double e = 1e-3;
  const cv::Point2d p = applyHomography(h, x, y);
  const cv::Point2d px = applyHomography(h, x + e, y) - p;
  const cv::Point2d py = applyHomography(h, x, y + e) - p;
  return std::sqrt(std::abs(px.x * py.y - px.y * py.x)) / e;
}

namespace {
void addDots(const cv::Matx33d& h, int id, Obstacles& o) {
  const auto slots = marker::slotsForId(id);
  for (int k = 0; k < marker::kSlotCount; ++k) {
    if (!slots[static_cast<size_t>(k)]) continue;
    const marker::Point2 c = marker::slotCentre(k);
    o.circles.push_back(imageCircle(h, c.x, c.y, marker::kDotRadius));
  }
}
void addSquare(const cv::Matx33d& h, double half, int skipSide, Obstacles& o) {
  const double xs[4] = {-half, half, half, -half}, ys[4] = {half, half, -half, -half};
  for (int i = 0; i < 4; ++i) {
    if (i == skipSide) continue;
    const int j = (i + 1) % 4;
    o.segments.push_back({applyHomography(h, xs[i], ys[i]), applyHomography(h, xs[j], ys[j])});
  }
}
}  // namespace

Obstacles diskObstacles(const cv::Matx33d& h, int id) {
  Obstacles o;
  addDots(h, id, o);
  addSquare(h, marker::kBodyHalfSide, -1, o);
  addSquare(h, marker::kQuietHalfSide, -1, o);
  return o;
}

Obstacles sideObstacles(const cv::Matx33d& h, int id, int side) {
  Obstacles o;
  addDots(h, id, o);
  o.circles.push_back(imageCircle(h, 0, 0, marker::kDiskRadius));
  addSquare(h, marker::kBodyHalfSide, side, o);
  addSquare(h, marker::kQuietHalfSide, -1, o);
  return o;
}

}  // namespace blurmatch::estimation

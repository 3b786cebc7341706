#include "estimation/edge_samples.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace blurmatch::estimation {

double Obstacles::clearancePx(const cv::Point2d& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& c : circles) {
    const double d = std::abs(std::hypot(p.x - c.centre.x, p.y - c.centre.y) - c.radiusPx) - c.slackPx;
    best = std::min(best, d);
  }
  for (const auto& s : segments) {
    const cv::Point2d ab = s.b - s.a, ap = p - s.a;
    const double len2 = ab.dot(ab);
    const double t = len2 > 0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = s.a + t * ab;
    best = std::min(best, std::hypot(p.x - q.x, p.y - q.y));
  }
  return best;
}

bool Obstacles::isClear(const cv::Point2d& p, double clearance) const {
  for (const auto& c : circles) {
    // |d - R| - slack >= clearance  <=>  d >= R + slack + clearance or d <= R - slack - clearance.
    const double dx = p.x - c.centre.x, dy = p.y - c.centre.y, d2 = dx * dx + dy * dy;
    const double outer = c.radiusPx + c.slackPx + clearance, inner = c.radiusPx - c.slackPx - clearance;
    if (d2 < outer * outer && (inner < 0 || d2 > inner * inner)) return false;
  }
  for (const auto& s : segments) {
    const cv::Point2d ab = s.b - s.a, ap = p - s.a;
    const double len2 = ab.dot(ab);
    const double t = len2 > 0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double dx = p.x - (s.a.x + t * ab.x), dy = p.y - (s.a.y + t * ab.y);
    if (dx * dx + dy * dy < clearance * clearance) return false;
  }
  return true;
}

Obstacles Obstacles::near(double x0, double y0, double x1, double y1, double clearance) const {
  Obstacles out;
  for (const auto& c : circles) {
    // The box's nearest and farthest points from the centre.
    const double nx = std::clamp(c.centre.x, x0, x1) - c.centre.x, ny = std::clamp(c.centre.y, y0, y1) - c.centre.y;
    const double fx = std::max(std::abs(x0 - c.centre.x), std::abs(x1 - c.centre.x));
    const double fy = std::max(std::abs(y0 - c.centre.y), std::abs(y1 - c.centre.y));
    const double dMin = std::sqrt(nx * nx + ny * ny), dMax = std::sqrt(fx * fx + fy * fy);
    const bool allOutside = dMin >= c.radiusPx + c.slackPx + clearance;
    const bool allInside = dMax <= c.radiusPx - c.slackPx - clearance;
    if (!allOutside && !allInside) out.circles.push_back(c);
  }
  for (const auto& s : segments) {
    // The segment's bounding box grown by the clearance, against the box.
    const double sx0 = std::min(s.a.x, s.b.x) - clearance, sx1 = std::max(s.a.x, s.b.x) + clearance;
    const double sy0 = std::min(s.a.y, s.b.y) - clearance, sy1 = std::max(s.a.y, s.b.y) + clearance;
    if (sx1 >= x0 && sx0 <= x1 && sy1 >= y0 && sy0 <= y1) out.segments.push_back(s);
  }
  return out;
}

EdgeProfile collectBand(const cv::Mat& image, const BandSpec& spec, const Obstacles& obstacles) {
  EdgeProfile out;
  out.originPx = spec.originPx;
  out.normal = spec.normal;
  out.normalRad = std::atan2(spec.normal.y, spec.normal.x);
  const cv::Point2d n = spec.normal;
  const cv::Point2d t(-n.y, n.x);
  const double hw = spec.lateralHalfWidthPx;
  // Bounding box of the band's four corners.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (double s : {spec.sMinPx, spec.sMaxPx})
    for (double q : {-hw, hw}) {
      const cv::Point2d p = spec.originPx + s * n + q * t;
      x0 = std::min(x0, p.x);
      x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y);
      y1 = std::max(y1, p.y);
    }
  const int ix0 = std::max(0, static_cast<int>(std::ceil(x0)));
  const int ix1 = std::min(image.cols - 1, static_cast<int>(std::floor(x1)));
  const int iy0 = std::max(0, static_cast<int>(std::ceil(y0)));
  const int iy1 = std::min(image.rows - 1, static_cast<int>(std::floor(y1)));
  const bool is16 = image.depth() == CV_16U;
  const Obstacles local = obstacles.near(x0, y0, x1, y1, spec.clearancePx);
  const size_t reserve = static_cast<size_t>(std::max(0.0, (spec.sMaxPx - spec.sMinPx) * (2 * hw + 1)));
  out.s.reserve(reserve);
  out.value.reserve(reserve);
  out.position.reserve(reserve);
  for (int y = iy0; y <= iy1; ++y) {
    for (int x = ix0; x <= ix1; ++x) {
      const cv::Point2d d(x - spec.originPx.x, y - spec.originPx.y);
      const double q = d.dot(t);
      if (std::abs(q) > hw) continue;
      const double s = d.dot(n) - 0.5 * spec.curvature * q * q;
      if (s < spec.sMinPx || s > spec.sMaxPx) continue;
      const cv::Point2d p(x, y);
      if (!local.isClear(p, spec.clearancePx)) continue;
      out.s.push_back(s);
      out.value.push_back(is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x));
      out.position.push_back(p);
    }
  }
  return out;
}

}  // namespace blurmatch::estimation

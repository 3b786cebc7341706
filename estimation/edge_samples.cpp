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
      if (obstacles.clearancePx(p) < spec.clearancePx) continue;
      out.s.push_back(s);
      out.value.push_back(is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x));
      out.position.push_back(p);
    }
  }
  return out;
}

}  // namespace blurmatch::estimation

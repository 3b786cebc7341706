#include "estimation/edge_samples.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "estimation/lens.h"

namespace blurmatch::estimation {

namespace {

// The squared distance from p to the segment's nearest point.
double distanceToSegment2(const cv::Point2d& p, const Obstacles::Segment& s) {
  const cv::Point2d ab = s.b - s.a, ap = p - s.a;
  const double len2 = ab.dot(ab);
  const double t = len2 > 0 ? std::clamp(ap.dot(ab) / len2, 0.0, 1.0) : 0.0;
  const double dx = p.x - (s.a.x + t * ab.x), dy = p.y - (s.a.y + t * ab.y);
  return dx * dx + dy * dy;
}
double distanceToSegment(const cv::Point2d& p, const Obstacles::Segment& s) { return std::sqrt(distanceToSegment2(p, s)); }

// The squared distance between two segments: 0 where they cross, else the
// least of their ends' from the other.
double segmentDistance2(const Obstacles::Segment& u, const Obstacles::Segment& v) {
  auto side = [](const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& p) {
    return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
  };
  const double d1 = side(u.a, u.b, v.a), d2 = side(u.a, u.b, v.b), d3 = side(v.a, v.b, u.a), d4 = side(v.a, v.b, u.b);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return 0.0;
  return std::min({distanceToSegment2(v.a, u), distanceToSegment2(v.b, u), distanceToSegment2(u.a, v),
                   distanceToSegment2(u.b, v)});
}

}  // namespace

double Obstacles::clearancePx(const cv::Point2d& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& c : circles) {
    const double d = std::abs(std::hypot(p.x - c.centre.x, p.y - c.centre.y) - c.radiusPx) - c.slackPx;
    best = std::min(best, d);
  }
  for (const auto& s : segments) best = std::min(best, distanceToSegment(p, s));
  return best;
}

Obstacles Obstacles::near(double x0, double y0, double x1, double y1, double clearance) const {
  Obstacles out;
  nearInto(x0, y0, x1, y1, clearance, out);
  return out;
}

void Obstacles::nearInto(double x0, double y0, double x1, double y1, double clearance, Obstacles& out) const {
  out.circles.clear();
  out.segments.clear();
  for (const auto& c : circles) {
    // The box's nearest and farthest points from the centre.
    const double nx = std::clamp(c.centre.x, x0, x1) - c.centre.x, ny = std::clamp(c.centre.y, y0, y1) - c.centre.y;
    const double fx = std::max(std::abs(x0 - c.centre.x), std::abs(x1 - c.centre.x));
    const double fy = std::max(std::abs(y0 - c.centre.y), std::abs(y1 - c.centre.y));
    // (squared: dMin >= outer, dMax <= inner without square roots)
    const double dMin2 = nx * nx + ny * ny, dMax2 = fx * fx + fy * fy;
    const double outer = c.radiusPx + c.slackPx + clearance, inner = c.radiusPx - c.slackPx - clearance;
    const bool allOutside = dMin2 >= outer * outer;
    const bool allInside = inner >= 0 && dMax2 <= inner * inner;
    if (!allOutside && !allInside) out.circles.push_back(c);
  }
  // (the box's centre and half diagonal)
  const cv::Point2d centre(0.5 * (x0 + x1), 0.5 * (y0 + y1));
  const double halfDiagonal = 0.5 * std::hypot(x1 - x0, y1 - y0);
  const bool isLine = x0 == x1 || y0 == y1;  // (a band's line of pixels)
  for (const auto& s : segments) {
    // The segment's bounding box grown by the clearance, against the box.
    const double sx0 = std::min(s.a.x, s.b.x) - clearance, sx1 = std::max(s.a.x, s.b.x) + clearance;
    const double sy0 = std::min(s.a.y, s.b.y) - clearance, sy1 = std::max(s.a.y, s.b.y) + clearance;
    if (!(sx1 >= x0 && sx0 <= x1 && sy1 >= y0 && sy0 <= y1)) continue;
    // A slanted segment's box covers much that is far from it. A line's
    // distance from the segment is exact; every point of any other box is at
    // least the centre's distance less the half diagonal from it.
    const double reach = clearance + 1e-9;  // (a margin for the roundings)
    const bool near = isLine ? segmentDistance2({cv::Point2d(x0, y0), cv::Point2d(x1, y1)}, s) < reach * reach
                             : distanceToSegment(centre, s) - halfDiagonal < reach;
    if (near) out.segments.push_back(s);
  }
}

namespace {

// The band through a lens: the sensor pixels whose undistorted centres fall in
// it, each with its distance in sensor pixels.
EdgeProfile collectBandThroughLens(const cv::Mat& image, const BandSpec& spec, const Obstacles& obstacles,
                                   const LensUndistortion& lens) {
  EdgeProfile out;
  out.originPx = spec.originPx;
  out.normal = spec.normal;
  // The band's extent along the normal and the clearance are sensor pixels
  // (what the blur reaches); in undistorted units they are divided by the
  // lens's scale at the origin.
  const double originScale = lens.sensorScale(spec.originPx, spec.normal, &out.normalRad);
  out.curvature = spec.curvature / originScale;
  const double sMin = spec.sMinPx / originScale, sMax = spec.sMaxPx / originScale;
  const double clearance = spec.clearancePx / originScale;
  const cv::Point2d n = spec.normal;
  const cv::Point2d t(-n.y, n.x);
  const double hw = spec.lateralHalfWidthPx;
  // The sensor's bounding box of the band: its outline sampled densely enough
  // that a side bent by the lens stays inside (plus a pixel).
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  double ux0 = 1e300, ux1 = -1e300, uy0 = 1e300, uy1 = -1e300;
  constexpr int kOutline = 16;
  for (int i = 0; i <= kOutline; ++i) {
    const double f = static_cast<double>(i) / kOutline;
    for (const auto& [s, q] : {std::pair{sMin, -hw + 2 * hw * f}, std::pair{sMax, -hw + 2 * hw * f},
                               std::pair{sMin + (sMax - sMin) * f, -hw}, std::pair{sMin + (sMax - sMin) * f, hw}}) {
      const cv::Point2d u = spec.originPx + s * n + q * t;
      ux0 = std::min(ux0, u.x), ux1 = std::max(ux1, u.x), uy0 = std::min(uy0, u.y), uy1 = std::max(uy1, u.y);
      const cv::Point2d p = lens.distort(u);
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
  }
  const int ix0 = std::max(0, static_cast<int>(std::ceil(x0 - 1.0)));
  const int ix1 = std::min({image.cols - 1, lens.width() - 1, static_cast<int>(std::floor(x1 + 1.0))});
  const int iy0 = std::max(0, static_cast<int>(std::ceil(y0 - 1.0)));
  const int iy1 = std::min({image.rows - 1, lens.height() - 1, static_cast<int>(std::floor(y1 + 1.0))});
  const bool is16 = image.depth() == CV_16U;
  const Obstacles local = obstacles.near(ux0, uy0, ux1, uy1, clearance);
  const bool allSites = spec.lattice.all();
  for (int y = iy0; y <= iy1; ++y) {
    for (int x = ix0; x <= ix1; ++x) {
      if (!allSites && !spec.lattice.at(x, y)) continue;
      const cv::Point2d u = lens.at(x, y);
      if (!std::isfinite(u.x)) continue;
      const cv::Point2d d = u - spec.originPx;
      const double q = d.dot(t);
      if (std::abs(q) > hw) continue;
      const double sU = d.dot(n) - 0.5 * spec.curvature * q * q;
      if (sU < sMin || sU > sMax) continue;
      if (!local.isClear(u, clearance)) continue;
      const double scale = lens.sensorScale(u, n);
      out.s.push_back(scale * sU);
      out.scale.push_back(scale);
      out.value.push_back(is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x));
      if (spec.positions) out.position.push_back(u);
    }
  }
  return out;
}

}  // namespace

EdgeProfile collectBand(const cv::Mat& image, const BandSpec& spec, const Obstacles& obstacles,
                        const LensUndistortion* lens) {
  if (lens) return collectBandThroughLens(image, spec, obstacles, *lens);
  EdgeProfile out;
  out.originPx = spec.originPx;
  out.normal = spec.normal;
  out.normalRad = std::atan2(spec.normal.y, spec.normal.x);
  out.curvature = spec.curvature;
  const size_t reserve = bandAreaPx(spec);
  out.s.reserve(reserve);
  out.value.reserve(reserve);
  if (spec.positions) out.position.reserve(reserve);
  const bool is16 = image.depth() == CV_16U;
  forEachBandPixel(image.size(), spec, obstacles, [&](int x, int y, double s) {
    out.s.push_back(s);
    out.value.push_back(is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x));
    if (spec.positions) out.position.emplace_back(x, y);
  });
  return out;
}

void sortBySignedDistance(EdgeProfile& p) {
  const size_t n = p.s.size();
  const bool withPosition = p.position.size() == n, withScale = p.scale.size() == n;
  // collectBand's pixels come nearly in order: an insertion sort in place,
  // each pixel moved back past the few before it with a larger s (stable, as
  // the sort by (s, index) below). Where that takes more than 4 moves a pixel
  // (the bands through a lens come by rows), the rest is left to the sort.
  size_t moves = 0;
  size_t i = 1;
  for (; i < n && moves <= 4 * n; ++i) {
    if (!(p.s[i] < p.s[i - 1])) continue;
    const double s = p.s[i], value = p.value[i];
    const cv::Point2d position = withPosition ? p.position[i] : cv::Point2d();
    const double scale = withScale ? p.scale[i] : 0.0;
    size_t j = i;
    for (; j > 0 && s < p.s[j - 1]; --j) {
      p.s[j] = p.s[j - 1], p.value[j] = p.value[j - 1];
      if (withPosition) p.position[j] = p.position[j - 1];
      if (withScale) p.scale[j] = p.scale[j - 1];
    }
    moves += i - j;
    p.s[j] = s, p.value[j] = value;
    if (withPosition) p.position[j] = position;
    if (withScale) p.scale[j] = scale;
  }
  if (i >= n) return;
  // (s, index) pairs side by side: the sort compares neighbours in memory
  std::vector<std::pair<double, uint32_t>> order(n);
  for (size_t k = 0; k < n; ++k) order[k] = {p.s[k], static_cast<uint32_t>(k)};
  std::sort(order.begin(), order.end());
  auto permute = [&](auto& v) {
    if (v.size() != n) return;
    std::remove_reference_t<decltype(v)> out(n);
    for (size_t k = 0; k < n; ++k) out[k] = v[order[k].second];
    v.swap(out);
  };
  permute(p.s);
  permute(p.value);
  permute(p.position);
  permute(p.scale);
}

}  // namespace blurmatch::estimation

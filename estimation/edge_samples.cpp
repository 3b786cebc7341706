#include "estimation/edge_samples.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "estimation/lens.h"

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
  for (int y = iy0; y <= iy1; ++y) {
    for (int x = ix0; x <= ix1; ++x) {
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
  const cv::Point2d n = spec.normal;
  const cv::Point2d t(-n.y, n.x);
  const double hw = spec.lateralHalfWidthPx;
  // The curvature moves the band's pixels along the normal by k q^2 / 2, at
  // most k hw^2 / 2: the band lies within the rectangle of d . n in [pMin, pMax].
  const double bend = 0.5 * spec.curvature * hw * hw;
  const double pMin = spec.sMinPx + std::min(0.0, bend), pMax = spec.sMaxPx + std::max(0.0, bend);
  // Bounding box of that rectangle's four corners.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (double s : {pMin, pMax})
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
  Obstacles row;  // local's near one line's span
  const size_t reserve = static_cast<size_t>(std::max(0.0, (spec.sMaxPx - spec.sMinPx) * (2 * hw + 1)));
  out.s.reserve(reserve);
  out.value.reserve(reserve);
  if (spec.positions) out.position.reserve(reserve);
  // Lines of pixels (rows or columns) across the band's shorter dimension.
  // A band longer along its normal than across (the disk's profiles): lines
  // across the normal's larger component (rows where it is n.y, columns where
  // n.x), taken in the normal's direction, so that the pixels come nearly in
  // order of s (each line a pixel further along the normal than the last) and
  // sortBySignedDistance has little to do. A band wider than long (the
  // sides): lines along the normal's larger component, each crossing the
  // band, with few obstacles near it. Each line only where it crosses that
  // rectangle (|q| <= hw, d . n in [pMin, pMax]): a span, half a pixel wider
  // on each side (the tests below decide, and a pixel they pass is never
  // outside it).
  auto narrow = [](double& lo, double& hi, double a, double b, double c0, double c1) {
    // a + b k within [c0, c1] (k px along the line)
    if (std::abs(b) < 1e-12) {
      if (a < c0 || a > c1) lo = 1, hi = 0;
      return;
    }
    double from = (c0 - a) / b, to = (c1 - a) / b;
    if (from > to) std::swap(from, to);
    lo = std::max(lo, from - 0.5), hi = std::min(hi, to + 0.5);
  };
  const bool byColumns = (std::abs(n.x) > std::abs(n.y)) == (spec.sMaxPx - spec.sMinPx >= 2.0 * hw);
  // (major: the lines' coordinate; minor: along each line)
  const int major0 = byColumns ? ix0 : iy0, major1 = byColumns ? ix1 : iy1;
  const int minor0 = byColumns ? iy0 : ix0, minor1 = byColumns ? iy1 : ix1;
  const double oMajor = byColumns ? spec.originPx.x : spec.originPx.y, oMinor = byColumns ? spec.originPx.y : spec.originPx.x;
  const double tMajor = byColumns ? t.x : t.y, tMinor = byColumns ? t.y : t.x;
  const double nMajor = byColumns ? n.x : n.y, nMinor = byColumns ? n.y : n.x;
  // A side's band crosses many obstacles' boxes, each of its lines few:
  // those of the line's span (the same answers there, near's promise).
  const bool perLine = local.circles.size() + local.segments.size() > 2;
  for (int i = 0; i <= major1 - major0; ++i) {
    const int c = nMajor >= 0 ? major0 + i : major1 - i;
    const double dMajor = c - oMajor;
    double lo = minor0, hi = minor1;
    narrow(lo, hi, dMajor * tMajor - oMinor * tMinor, tMinor, -hw, hw);
    narrow(lo, hi, dMajor * nMajor - oMinor * nMinor, nMinor, pMin, pMax);
    if (!(lo <= hi)) continue;
    const int ka = std::max(minor0, static_cast<int>(std::ceil(lo))), kb = std::min(minor1, static_cast<int>(std::floor(hi)));
    if (perLine) {
      if (byColumns) local.nearInto(c, ka, c, kb, spec.clearancePx, row);
      else local.nearInto(ka, c, kb, c, spec.clearancePx, row);
    }
    const Obstacles& here = perLine ? row : local;
    for (int k = ka; k <= kb; ++k) {
      const int x = byColumns ? c : k, y = byColumns ? k : c;
      const cv::Point2d d(x - spec.originPx.x, y - spec.originPx.y);
      const double q = d.dot(t);
      if (std::abs(q) > hw) continue;
      const double s = d.dot(n) - 0.5 * spec.curvature * q * q;
      if (s < spec.sMinPx || s > spec.sMaxPx) continue;
      const cv::Point2d p(x, y);
      if (!here.isClear(p, spec.clearancePx)) continue;
      out.s.push_back(s);
      out.value.push_back(is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x));
      if (spec.positions) out.position.push_back(p);
    }
  }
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

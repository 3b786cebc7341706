// The pixels of an edge profile: every pixel whose centre lies in a thin band
// along the edge's normal, with its signed distance to the edge (no resampling,
// no interpolation: the fit sees the pixels themselves), keeping only the pixels
// that no other edge of the marker can reach through the blur.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace blurmatch::estimation {

// The other edges of the marker near a profile, in image pixels: circles (the ID
// dots, the disk) and segments (the body's sides, the quiet zone's border).
struct Obstacles {
  struct Circle {
    cv::Point2d centre;
    double radiusPx = 0;
    double slackPx = 0;  // how far the true (elliptic) outline strays from the circle
  };
  struct Segment {
    cv::Point2d a, b;
  };
  std::vector<Circle> circles;
  std::vector<Segment> segments;

  // Distance from p to the nearest obstacle's outline (px); +inf if none.
  double clearancePx(const cv::Point2d& p) const;
  // clearancePx(p) >= clearance, without square roots (the bands' hot loop).
  bool isClear(const cv::Point2d& p, double clearance) const;
  // Only the obstacles that come within `clearance` of some point of the box
  // [x0, x1] x [y0, y1]: for points in the box, isClear answers the same.
  Obstacles near(double x0, double y0, double x1, double y1, double clearance) const;
  // near's answer written to `out` (its vectors' storage reused: no
  // allocation once they have grown).
  void nearInto(double x0, double y0, double x1, double y1, double clearance, Obstacles& out) const;
};

inline bool Obstacles::isClear(const cv::Point2d& p, double clearance) const {
  for (const auto& c : circles) {
    // |d - R| - slack >= clearance  <=>  d >= R + slack + clearance or d <= R - slack - clearance.
    const double dx = p.x - c.centre.x, dy = p.y - c.centre.y, d2 = dx * dx + dy * dy;
    const double outer = c.radiusPx + c.slackPx + clearance, inner = c.radiusPx - c.slackPx - clearance;
    if (d2 < outer * outer && (inner < 0 || d2 > inner * inner)) return false;
  }
  const double c2 = clearance * clearance;
  for (const auto& s : segments) {
    // The distance to the nearest point of the segment, squared: to an end
    // beyond it, else to its line (times |ab|^2: no division).
    const double abx = s.b.x - s.a.x, aby = s.b.y - s.a.y, apx = p.x - s.a.x, apy = p.y - s.a.y;
    const double len2 = abx * abx + aby * aby, along = apx * abx + apy * aby, ap2 = apx * apx + apy * apy;
    if (along <= 0 || !(len2 > 0)) {
      if (ap2 < c2) return false;
    } else if (along >= len2) {
      const double bpx = p.x - s.b.x, bpy = p.y - s.b.y;
      if (bpx * bpx + bpy * bpy < c2) return false;
    } else if (ap2 * len2 - along * along < c2 * len2) {
      return false;
    }
  }
  return true;
}

// One profile: an edge point, the unit normal towards the bright side, and the
// pixels of the band. s is the pixel centre's signed distance (px, + towards the
// bright side) to the edge, corrected for the edge's curvature to second order.
struct EdgeProfile {
  cv::Point2d originPx;
  cv::Point2d normal;  // unit, towards the bright side
  double normalRad = 0;  // atan2(normal.y, normal.x), image axes
  std::vector<double> s;
  std::vector<double> value;
  std::vector<cv::Point2d> position;  // pixel centres (for line fits across a side)
  // Through a lens (collectBand with a LensUndistortion): `position`, the
  // origin and the normal are undistorted coordinates, `s` is in sensor pixels,
  // and scale[i] turns pixel i's distance along the undistorted normal into
  // sensor pixels (empty without a lens: 1). normalRad is the sensor's normal.
  std::vector<double> scale;
  // The edge's curvature (1 / radius, px^-1, in sensor pixels) that s was
  // corrected for; 0 for a straight edge.
  double curvature = 0;
};

// The pixels a band may take: all (a monochrome sensor), or the sites of one
// channel of a colour filter array, which repeats every 2 x 2 pixels (a Bayer
// channel: green a quincunx, red and blue every other row and column). Pixel
// (x, y) is taken where keep[(y & 1) * 2 + (x & 1)].
struct SampleLattice {
  std::array<bool, 4> keep{true, true, true, true};
  bool all() const { return keep[0] && keep[1] && keep[2] && keep[3]; }
  bool at(int x, int y) const { return keep[static_cast<size_t>(((y & 1) << 1) | (x & 1))]; }
};

struct BandSpec {
  cv::Point2d originPx;
  cv::Point2d normal;         // unit, towards the bright side
  double curvature = 0;       // 1 / radius (px^-1), > 0 when the edge bends towards the bright side
  double sMinPx = -5, sMaxPx = 5;
  double lateralHalfWidthPx = 1.0;
  double clearancePx = 3.0;   // keep pixels at least this far from every obstacle
  bool positions = true;      // keep each pixel's centre (the side fits need them, the disk's profiles not)
  SampleLattice lattice;      // the sites taken (default: every pixel)
};

// Collects the band's pixels from `image` (CV_8UC1 or CV_16UC1). Returns the
// profile (possibly with no pixels, e.g. outside the image). The pixels come
// by lines (rows or columns), each line's in increasing x or y, the lines in
// the normal's direction. A band longer along its normal than across: lines
// across the normal's larger component (rows where |n.y| >= |n.x|), so that
// the pixels come nearly in order of s. A band wider than long: lines along it.
// With `lens`, the spec and the obstacles are in undistorted coordinates
// (lens.h) and the band is the set of sensor pixels whose undistorted centres
// fall in it.
class LensUndistortion;
EdgeProfile collectBand(const cv::Mat& image, const BandSpec& spec, const Obstacles& obstacles,
                        const LensUndistortion* lens = nullptr);

// The pixels of the band without a lens, as collectBand takes them and in its
// order: visit(x, y, s) for each pixel of an image of `size` (s as
// EdgeProfile's). For callers that keep the pixels their own way.
template <typename Visit>
void forEachBandPixel(const cv::Size& size, const BandSpec& spec, const Obstacles& obstacles, Visit&& visit);

// About how many pixels the band holds (its rectangle's area, a line more
// across): for reserving storage.
inline size_t bandAreaPx(const BandSpec& spec) {
  return static_cast<size_t>(std::max(0.0, (spec.sMaxPx - spec.sMinPx) * (2 * spec.lateralHalfWidthPx + 1)));
}

// Puts the profile's pixels in order of s (each with its value, position and
// scale; stable): the fits then find the pixels within the blur's reach by bisection
// and take the others, where the ESF is 0 or 1, from running sums.
void sortBySignedDistance(EdgeProfile& p);

// forEachBandPixel's loop (collectBand's).
template <typename Visit>
void forEachBandPixel(const cv::Size& size, const BandSpec& spec, const Obstacles& obstacles, Visit&& visit) {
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
  const int ix1 = std::min(size.width - 1, static_cast<int>(std::floor(x1)));
  const int iy0 = std::max(0, static_cast<int>(std::ceil(y0)));
  const int iy1 = std::min(size.height - 1, static_cast<int>(std::floor(y1)));
  // The obstacles near the band, and near one line's span: scratch kept by
  // the thread (no allocation a band once they have grown).
  thread_local Obstacles local, row;
  obstacles.nearInto(x0, y0, x1, y1, spec.clearancePx, local);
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
  // A band near several obstacles, or one whose lines are long (a side's,
  // where most lines are clear of the neighbouring sides it meets at its
  // ends), tests each line's pixels only against the obstacles near that
  // line (the same answers there, near's promise).
  const size_t nearby = local.circles.size() + local.segments.size();
  const bool perLine = nearby > 2 || (nearby > 0 && std::min(spec.sMaxPx - spec.sMinPx, 2.0 * hw) >= 8.0);
  const bool allSites = spec.lattice.all();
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
      if (!allSites && !spec.lattice.at(x, y)) continue;
      const cv::Point2d d(x - spec.originPx.x, y - spec.originPx.y);
      const double q = d.dot(t);
      if (std::abs(q) > hw) continue;
      const double s = d.dot(n) - 0.5 * spec.curvature * q * q;
      if (s < spec.sMinPx || s > spec.sMaxPx) continue;
      const cv::Point2d p(x, y);
      if (!here.isClear(p, spec.clearancePx)) continue;
      visit(x, y, s);
    }
  }
}

}  // namespace blurmatch::estimation

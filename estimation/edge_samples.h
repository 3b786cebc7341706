// The pixels of an edge profile: every pixel whose centre lies in a thin band
// along the edge's normal, with its signed distance to the edge (no resampling,
// no interpolation: the fit sees the pixels themselves), keeping only the pixels
// that no other edge of the marker can reach through the blur.
#pragma once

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

struct BandSpec {
  cv::Point2d originPx;
  cv::Point2d normal;         // unit, towards the bright side
  double curvature = 0;       // 1 / radius (px^-1), > 0 when the edge bends towards the bright side
  double sMinPx = -5, sMaxPx = 5;
  double lateralHalfWidthPx = 1.0;
  double clearancePx = 3.0;   // keep pixels at least this far from every obstacle
  bool positions = true;      // keep each pixel's centre (the side fits need them, the disk's profiles not)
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

// Puts the profile's pixels in order of s (each with its value, position and
// scale; stable): the fits then find the pixels within the blur's reach by bisection
// and take the others, where the ESF is 0 or 1, from running sums.
void sortBySignedDistance(EdgeProfile& p);

}  // namespace blurmatch::estimation

#include "estimation/detect.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "marker/marker_spec.h"

namespace blurmatch::estimation {

void convexHullOfContour(const std::vector<cv::Point>& contour, std::vector<cv::Point>& hull) {
  const size_t n = contour.size();
  if (n < 3) {
    cv::convexHull(contour, hull);
    return;
  }
  std::vector<cv::Point> corners;
  corners.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const cv::Point before = contour[(i + n - 1) % n], at = contour[i], after = contour[(i + 1) % n];
    if (at - before != after - at) corners.push_back(at);
  }
  cv::convexHull(corners.size() >= 3 ? corners : contour, hull);
}

namespace {

constexpr int kThresholdOffset = 5;  // grey levels below the local mean that make a pixel dark

// Bilinear read of an image (8 or 16 bit) at a sub-pixel position; NaN outside.
double sampleBilinear(const cv::Mat& img, double x, double y) {
  if (!(x >= 0 && y >= 0 && x <= img.cols - 1 && y <= img.rows - 1)) return std::nan("");
  const int x0 = std::min(static_cast<int>(x), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int y0 = std::min(static_cast<int>(y), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const double fx = x - x0, fy = y - y0;
  auto at = [&](int xx, int yy) -> double {
    xx = std::min(xx, img.cols - 1);
    yy = std::min(yy, img.rows - 1);
    return img.depth() == CV_16U ? img.at<uint16_t>(yy, xx) : img.at<uint8_t>(yy, xx);
  };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double signedArea(const std::array<cv::Point2d, 4>& q) {
  double a = 0;
  for (int i = 0; i < 4; ++i) a += q[i].x * q[(i + 1) % 4].y - q[(i + 1) % 4].x * q[i].y;
  return 0.5 * a;
}

cv::Matx33d homographyFromCorners(const std::array<cv::Point2d, 4>& imageCorners) {
  const auto unit = marker::cornersUnit();
  std::vector<cv::Point2f> src, dst;
  for (int i = 0; i < 4; ++i) {
    src.emplace_back(static_cast<float>(unit[i].x), static_cast<float>(unit[i].y));
    dst.emplace_back(static_cast<float>(imageCorners[i].x), static_cast<float>(imageCorners[i].y));
  }
  cv::Mat h = cv::getPerspectiveTransform(src, dst, cv::DECOMP_LU);
  cv::Matx33d out;
  h.convertTo(cv::Mat(3, 3, CV_64F, out.val), CV_64F);
  return out;
}

// Intersection of two lines given as (point, direction); false if parallel.
bool intersect(const cv::Vec4f& a, const cv::Vec4f& b, cv::Point2d& out) {
  const double d1x = a[0], d1y = a[1], p1x = a[2], p1y = a[3];
  const double d2x = b[0], d2y = b[1], p2x = b[2], p2y = b[3];
  const double den = d1x * d2y - d1y * d2x;
  if (std::abs(den) < 1e-9) return false;
  const double t = ((p2x - p1x) * d2y - (p2y - p1y) * d2x) / den;
  out = {p1x + t * d1x, p1y + t * d1y};
  return true;
}

// Refines the quadrilateral `quad` (positive orientation) by a line fit to the
// contour points near the middle of each side.
// A line through `pts` minimising the Huber loss of the points' distances
// (C = 1.345 px, as cv::fitLine's DIST_HUBER): iteratively reweighted total
// least squares from the plain fit, to 1e-6 px. The estimator cv::fitLine
// gives, without its restarts from random subsets (a tenth of stage A's time
// went to them). Returns (vx, vy, x0, y0) as cv::fitLine does.
cv::Vec4f huberLine(const std::vector<cv::Point2f>& pts) {
  constexpr double kHuberC = 1.345;
  const size_t n = pts.size();
  std::vector<double> w(n, 1.0);
  double cx = 0, cy = 0, vx = 1, vy = 0;
  for (int it = 0; it < 20; ++it) {
    double sw = 0, mx = 0, my = 0;
    for (size_t i = 0; i < n; ++i) sw += w[i], mx += w[i] * pts[i].x, my += w[i] * pts[i].y;
    mx /= sw, my /= sw;
    double sxx = 0, sxy = 0, syy = 0;
    for (size_t i = 0; i < n; ++i) {
      const double dx = pts[i].x - mx, dy = pts[i].y - my;
      sxx += w[i] * dx * dx, sxy += w[i] * dx * dy, syy += w[i] * dy * dy;
    }
    const double angle = 0.5 * std::atan2(2.0 * sxy, sxx - syy);
    const double nvx = std::cos(angle), nvy = std::sin(angle);
    const bool settled = it > 0 && std::hypot(mx - cx, my - cy) < 1e-6 && std::abs(nvx * vy - nvy * vx) < 1e-8;
    cx = mx, cy = my, vx = nvx, vy = nvy;
    if (settled) break;
    for (size_t i = 0; i < n; ++i) {
      const double d = std::abs((pts[i].x - cx) * vy - (pts[i].y - cy) * vx);
      w[i] = d <= kHuberC ? 1.0 : kHuberC / d;
    }
  }
  return cv::Vec4f(static_cast<float>(vx), static_cast<float>(vy), static_cast<float>(cx), static_cast<float>(cy));
}

// `scale` maps the contour's pixels to the frame's: x -> scale x + (scale - 1) / 2
// (the contour may come from a downscaled copy).
std::array<cv::Point2d, 4> refineByLines(const std::vector<cv::Point>& contour, const std::array<cv::Point2d, 4>& quad,
                                         double scale) {
  const double off = 0.5 * (scale - 1.0);
  std::array<cv::Vec4f, 4> lines;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = quad[i], b = quad[(i + 1) % 4];
    const cv::Point2d d = b - a;
    const double len = std::hypot(d.x, d.y);
    const cv::Point2d u = d / len;
    const double tol = std::max(2.5, 0.05 * len);
    std::vector<cv::Point2f> pts;
    for (const auto& pi : contour) {
      const cv::Point2d p(scale * pi.x + off, scale * pi.y + off);
      const cv::Point2d v = p - a;
      const double along = v.dot(u) / len;
      const double across = std::abs(v.x * u.y - v.y * u.x);
      if (along > 0.15 && along < 0.85 && across < tol) pts.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    }
    if (pts.size() < 4) {
      lines[i] = cv::Vec4f(static_cast<float>(u.x), static_cast<float>(u.y), static_cast<float>(a.x), static_cast<float>(a.y));
    } else {
      lines[i] = huberLine(pts);
    }
  }
  std::array<cv::Point2d, 4> out = quad;
  for (int i = 0; i < 4; ++i) {
    cv::Point2d c;
    // Corner i is where side i-1 (ending at i) meets side i (starting at i).
    if (intersect(lines[(i + 3) % 4], lines[i], c)) out[i] = c;
  }
  return out;
}

struct SlotReading {
  std::array<bool, marker::kSlotCount> slots{};
  double ink = 0, paper = 0;
  bool valid = false;
  // Every disk sample brighter than every body sample by a margin: a marker-like
  // pattern rather than texture or noise.
  bool separated = false;
};

SlotReading readSlots(const cv::Mat& img, const cv::Matx33d& h) {
  SlotReading r;
  std::vector<double> ink, paper;
  for (int k = 0; k < marker::kSlotCount; ++k) {
    // Body between slots: at 30 k degrees on the slot circle, 0.063 s from the dots.
    const double a = k * std::numbers::pi / 6.0;
    for (double rad : {0.34, 0.38, 0.42}) {
      const cv::Point2d p = applyHomography(h, rad * std::cos(a), rad * std::sin(a));
      const double v = sampleBilinear(img, p.x, p.y);
      if (!std::isnan(v)) ink.push_back(v);
    }
    const double rad = 0.08 + 0.06 * (k % 2);
    const cv::Point2d p = applyHomography(h, rad * std::cos(a), rad * std::sin(a));
    const double v = sampleBilinear(img, p.x, p.y);
    if (!std::isnan(v)) paper.push_back(v);
  }
  if (ink.size() < 18 || paper.size() < 8) return r;
  r.ink = median(ink);
  r.paper = median(paper);
  const double inkMax = *std::max_element(ink.begin(), ink.end());
  const double paperMin = *std::min_element(paper.begin(), paper.end());
  r.separated = paperMin - inkMax > 0.25 * (r.paper - r.ink);
  const double threshold = 0.5 * (r.ink + r.paper);
  for (int k = 0; k < marker::kSlotCount; ++k) {
    const marker::Point2 c = marker::slotCentre(k);
    double sum = 0;
    int n = 0;
    const double off = 0.012;
    const double dxy[5][2] = {{0, 0}, {off, 0}, {-off, 0}, {0, off}, {0, -off}};
    for (const auto& d : dxy) {
      const cv::Point2d p = applyHomography(h, c.x + d[0], c.y + d[1]);
      const double v = sampleBilinear(img, p.x, p.y);
      if (std::isnan(v)) continue;
      sum += v;
      ++n;
    }
    if (n == 0) return r;
    r.slots[static_cast<size_t>(k)] = sum / n > threshold;
  }
  r.valid = true;
  return r;
}

// True when the region inside `contour` is ink on a sheet of paper: its dark
// pixels (`binary`, the threshold's) much darker than a ring around its convex
// hull, and both the ink and the ring even. The
// ring is outside the hull: a marker cut through its body leaves a contour
// around the band of ink the adaptive threshold marks (its inner side follows
// the ink's inside, the circle and the dots), and what the hull encloses
// beyond the band is the marker's own.
bool darkInside(const cv::Mat& image, const cv::Mat& binary, const std::vector<cv::Point>& contour) {
  cv::Rect box = cv::boundingRect(contour);
  const int pad = 6;
  box = cv::Rect(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad) & cv::Rect(0, 0, image.cols, image.rows);
  cv::Mat inside = cv::Mat::zeros(box.size(), CV_8UC1), hullMask = cv::Mat::zeros(box.size(), CV_8UC1);
  std::vector<std::vector<cv::Point>> shifted(1), hull(1);
  for (const auto& p : contour) shifted[0].push_back(p - box.tl());
  convexHullOfContour(shifted[0], hull[0]);
  cv::drawContours(inside, shifted, 0, cv::Scalar(255), cv::FILLED);
  // Only what the threshold found dark: the holes (the circle, the dots) are not ink.
  cv::bitwise_and(inside, binary(box), inside);
  cv::drawContours(hullMask, hull, 0, cv::Scalar(255), cv::FILLED);
  cv::Mat grown, ring;
  cv::dilate(hullMask, grown, cv::Mat(), cv::Point(-1, -1), pad - 1);
  cv::subtract(grown, hullMask, ring);
  cv::Mat roi = image(box);
  cv::Scalar inMean, inSd, outMean, outSd;
  cv::meanStdDev(roi, inMean, inSd, inside);
  cv::meanStdDev(roi, outMean, outSd, ring);
  const double in = inMean[0], out = outMean[0], contrast = out - in;
  // Ink on paper: the inside far darker than its surround (printed ink reflects a
  // fraction of the paper), and the surround one even sheet of paper, not the next
  // shade of a gradient (a test pattern's bands) nor a cluttered scene.
  return contrast > 0.5 * out && outSd[0] < 0.2 * contrast && inSd[0] < 0.25 * contrast;
}

// True when the outline's convex hull is a polygon whose sides away from the
// image border are straight edges of the contour: sampled every 2 px, at least
// 85 % of each such side's length has a contour point within 2.5 px (a cut
// marker's sides; a ragged blob's hull spans its hollows with chords that no
// contour point lies on). Points inside the hull (the inner side of a cut
// marker's band of ink) do not count against it.
bool straightOutline(const std::vector<cv::Point>& contour, const cv::Size& size) {
  std::vector<cv::Point> hull, poly;
  convexHullOfContour(contour, hull);
  cv::approxPolyDP(hull, poly, 0.02 * cv::arcLength(hull, true), true);
  if (poly.size() < 3 || poly.size() > 8) return false;
  auto onBorder = [&](const cv::Point2d& p) {
    return p.x <= 2 || p.y <= 2 || p.x >= size.width - 3 || p.y >= size.height - 3;
  };
  struct Side {
    cv::Point2d a, u;
    double length;
    std::vector<bool> hit;
  };
  std::vector<Side> sides;
  double inner = 0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const cv::Point2d a = poly[i], b = poly[(i + 1) % poly.size()];
    const double length = cv::norm(b - a);
    // A side along the border (both ends within 10 px of one edge of the image:
    // the threshold's window reaches past the cut) is the cut, not the marker's.
    const double w = size.width - 1, h = size.height - 1, m = 10;
    const bool alongBorder = (a.x <= m && b.x <= m) || (a.y <= m && b.y <= m) || (a.x >= w - m && b.x >= w - m) ||
                             (a.y >= h - m && b.y >= h - m);
    if (length < 1 || alongBorder) continue;
    sides.push_back({a, (b - a) / length, length, std::vector<bool>(static_cast<size_t>(length / 2) + 1, false)});
    inner += length;
  }
  if (sides.empty() || inner < 40) return false;
  // Each side's line refit to the contour points near it (the simplified
  // polygon's vertices are hull points, off the true corners by the blur).
  for (auto& sd : sides) {
    cv::Point2d mean(0, 0);
    std::vector<cv::Point2d> near;
    for (const auto& p : contour) {
      const cv::Point2d q(p.x, p.y), d = q - sd.a;
      const double t = d.x * sd.u.x + d.y * sd.u.y;
      if (onBorder(q) || t < 0.1 * sd.length || t > 0.9 * sd.length || std::abs(d.x * sd.u.y - d.y * sd.u.x) >= 6.0)
        continue;
      near.push_back(q);
      mean += q;
    }
    if (near.size() < 10) continue;
    mean /= static_cast<double>(near.size());
    double sxx = 0, sxy = 0, syy = 0;
    for (const auto& q : near) {
      const cv::Point2d d = q - mean;
      sxx += d.x * d.x, sxy += d.x * d.y, syy += d.y * d.y;
    }
    const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
    const cv::Point2d u(std::cos(angle), std::sin(angle));
    const cv::Point2d a = mean + u * ((sd.a - mean).x * u.x + (sd.a - mean).y * u.y);
    sd.a = a, sd.u = u.x * sd.u.x + u.y * sd.u.y >= 0 ? u : -u;
  }
  for (const auto& p : contour) {
    const cv::Point2d q(p.x, p.y);
    if (onBorder(q)) continue;
    for (auto& sd : sides) {
      const cv::Point2d d = q - sd.a;
      const double t = d.x * sd.u.x + d.y * sd.u.y;
      if (t < 0 || t >= sd.length || std::abs(d.x * sd.u.y - d.y * sd.u.x) >= 2.5) continue;
      sd.hit[static_cast<size_t>(t / 2)] = true;
    }
  }
  for (const auto& sd : sides) {
    // The bins at a side's ends touch the corners (rounded by the blur): not counted.
    const size_t n = sd.hit.size();
    if (n < 6) continue;
    size_t covered = 0;
    for (size_t k = 1; k + 1 < n; ++k) covered += sd.hit[k] ? 1 : 0;
    if (covered < 0.85 * static_cast<double>(n - 2)) return false;
  }
  return true;
}

// Rank of outcomes when several candidates fail: the most informative wins.
int statusRank(const std::string& s) {
  if (s == "ok") return 10;
  if (s == "wrong_id") return 9;
  if (s == "saturated") return 8;
  if (s == "too_small") return 7;
  if (s == "partial") return 6;
  if (s == "unreadable") return 5;
  return 0;
}

}  // namespace

cv::Point2d applyHomography(const cv::Matx33d& h, double x, double y) {
  const double w = h(2, 0) * x + h(2, 1) * y + h(2, 2);
  return {(h(0, 0) * x + h(0, 1) * y + h(0, 2)) / w, (h(1, 0) * x + h(1, 1) * y + h(1, 2)) / w};
}

cv::Matx33d markerHomography(const std::array<cv::Point2d, 4>& cornersPx) { return homographyFromCorners(cornersPx); }

namespace {
// The rows of darkerThanSurround and halfResolution, with the pointers
// restrict-qualified: without, GCC cannot tell the rows apart and leaves the
// loops scalar (ten times slower). The window sums in unsigned arithmetic: an
// integral image past 2^31 wraps, and the differences are still exact.
void darkerRow(const uint8_t* __restrict s, const int32_t* __restrict top, const int32_t* __restrict bottom,
               uint8_t* __restrict d, int cols, int block, int offset) {
  const uint32_t n = static_cast<uint32_t>(block) * static_cast<uint32_t>(block);
  for (int x = 0; x < cols; ++x) {
    const uint32_t sum = static_cast<uint32_t>(bottom[x + block]) - static_cast<uint32_t>(bottom[x]) -
                         static_cast<uint32_t>(top[x + block]) + static_cast<uint32_t>(top[x]);
    // (in 32 bits: block is at most 2047, so n (2 (255 + offset) + 1) < 2^31 for offsets up to 250)
    const int32_t need = static_cast<int32_t>(n) * (2 * (static_cast<int32_t>(s[x]) + offset) - 1);
    d[x] = 2 * static_cast<int32_t>(sum) >= need ? 255 : 0;
  }
}
void halfRow(const uint8_t* __restrict a, const uint8_t* __restrict b, uint8_t* __restrict d, int n) {
  for (int x = 0; x < n; ++x)
    d[x] = static_cast<uint8_t>((a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1] + 2) >> 2);
}
}  // namespace

// As cv::adaptiveThreshold with ADAPTIVE_THRESH_MEAN_C and THRESH_BINARY_INV:
// 255 where src - round(mean) <= -offset, the mean over the block x block
// window with the borders replicated. Here without a mean image: with S the
// window's sum and n = block^2, round(S / n) >= src + offset (halves rounded
// up) is 2 S >= n (2 (src + offset) - 1), exact in integers. S from the
// integral image of the frame padded by replication (cv::integral, four reads
// a pixel), where cv::boxFilter's running sums took twice as long. OpenCV
// rounds S / n in floats, so a window whose mean is within float rounding of a
// half may come out the other way: in the tests' images no pixel differs.
cv::Mat darkerThanSurround(const cv::Mat& src, int block, int offset) {
  if (block > 2047 || offset > 250 || offset < -250) {  // beyond darkerRow's 32-bit sums
    cv::Mat dst;
    cv::adaptiveThreshold(src, dst, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block, offset);
    return dst;
  }
  const int half = block / 2;
  cv::Mat padded, sums;
  cv::copyMakeBorder(src, padded, half, half, half, half, cv::BORDER_REPLICATE);
  cv::integral(padded, sums, CV_32S);
  cv::Mat dst(src.size(), CV_8UC1);
  for (int y = 0; y < src.rows; ++y)
    darkerRow(src.ptr<uint8_t>(y), sums.ptr<int32_t>(y), sums.ptr<int32_t>(y + block), dst.ptr<uint8_t>(y), src.cols,
              block, offset);
  return dst;
}

// As cv::resize's INTER_AREA for a factor of 2: (a + b + c + d + 2) >> 2.
cv::Mat halfResolution(const cv::Mat& src) {
  cv::Mat dst;
  if (src.cols % 2 || src.rows % 2) {
    cv::resize(src, dst, cv::Size(src.cols / 2, src.rows / 2), 0, 0, cv::INTER_AREA);
    return dst;
  }
  dst.create(src.rows / 2, src.cols / 2, CV_8UC1);
  for (int y = 0; y < dst.rows; ++y) halfRow(src.ptr<uint8_t>(2 * y), src.ptr<uint8_t>(2 * y + 1), dst.ptr<uint8_t>(y), dst.cols);
  return dst;
}

Detection detectMarker(const cv::Mat& image, const DetectOptions& options) {
  Detection best;
  best.message = "no dark quadrilateral with a light surround found";
  try {
    if (image.empty() || image.channels() != 1 || (image.depth() != CV_8U && image.depth() != CV_16U)) {
      best.status = "unreadable";
      best.message = "the image is empty or not 8/16-bit grayscale";
      return best;
    }
    cv::Mat gray8;
    if (image.depth() == CV_16U) {
      double maxVal = 0;
      cv::minMaxLoc(image, nullptr, &maxVal);
      image.convertTo(gray8, CV_8U, maxVal > 0 ? 255.0 / maxVal : 1.0);
    } else {
      gray8 = image;
    }
    // In frames of 600 px and more (across the short side), candidates come from a
    // half-resolution copy (a quarter of the pixels to binarise and trace); their
    // corners are mapped back and refined at full resolution by the line fits, and
    // process (C) fits the edges themselves.
    const int scale = std::min(image.cols, image.rows) >= 600 ? 2 : 1;
    cv::Mat small = gray8;
    if (scale > 1) small = halfResolution(gray8);
    const int minDim = std::min(small.cols, small.rows);
    int block = std::max(31 / scale, minDim / 8) | 1;
    const cv::Mat binary = darkerThanSurround(small, block, kThresholdOffset);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(binary, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
    const double full = scale, fullOff = 0.5 * (scale - 1);

    for (const auto& contour : contours) {
      if (static_cast<double>(contour.size()) < 40.0 / scale) continue;
      const double area = std::abs(cv::contourArea(contour));
      if (area < 150.0 / (scale * scale)) continue;
      std::vector<cv::Point> hull;
      convexHullOfContour(contour, hull);
      const double perimeter = cv::arcLength(hull, true);
      Detection d;
      bool touchesBorder = false;
      for (const auto& p : contour)
        if (p.x <= 1 || p.y <= 1 || p.x >= small.cols - 2 || p.y >= small.rows - 2) touchesBorder = true;
      const cv::RotatedRect box = cv::minAreaRect(hull);
      const double hullSide = full * std::max(box.size.width, box.size.height);
      if (touchesBorder && hullSide >= 0.5 * options.minSidePx && straightOutline(contour, small.size()) && darkInside(small, binary, contour)) {
        d.status = "partial";
        d.message = "the marker is cut by the image border";
        if (statusRank(d.status) > statusRank(best.status)) best = d;
        continue;
      }
      std::vector<cv::Point> poly;
      cv::approxPolyDP(hull, poly, 0.03 * perimeter, true);
      if (poly.size() != 4 || !cv::isContourConvex(poly)) continue;
      if (area < 0.8 * std::abs(cv::contourArea(poly))) continue;

      std::array<cv::Point2d, 4> quad;
      for (int i = 0; i < 4; ++i) quad[i] = cv::Point2d(full * poly[i].x + fullOff, full * poly[i].y + fullOff);
      if (signedArea(quad) < 0) std::reverse(quad.begin(), quad.end());

      if (touchesBorder) continue;
      quad = refineByLines(contour, quad, full);
      double minSide = 1e300;
      for (int i = 0; i < 4; ++i) minSide = std::min(minSide, cv::norm(quad[(i + 1) % 4] - quad[i]));

      const cv::Matx33d h0 = homographyFromCorners(quad);
      SlotReading reading = readSlots(image, h0);
      if (!reading.valid) continue;
      if (reading.paper - reading.ink < 0.03 * options.saturationLevel) continue;  // not a marker: no contrast
      if (!reading.separated) continue;
      if (minSide < options.minSidePx) {
        std::ostringstream m;
        m << "the marker's shortest side is " << minSide << " px, below the minimum of " << options.minSidePx << " px";
        d.status = "too_small";
        d.message = m.str();
        if (statusRank(d.status) > statusRank(best.status)) best = d;
        continue;
      }
      const auto decoded = marker::decodeSlots(reading.slots);
      if (!decoded) {
        d.status = "unreadable";
        d.message = "a quadrilateral was found but its ID slots do not decode";
        if (statusRank(d.status) > statusRank(best.status)) best = d;
        continue;
      }
      // The true corner i is observed where the assumed frame has corner i - q.
      std::array<cv::Point2d, 4> ordered;
      for (int i = 0; i < 4; ++i) ordered[i] = quad[(i - decoded->quarterTurns + 4) % 4];
      d.cornersPx = ordered;
      d.markerToImage = homographyFromCorners(ordered);
      d.markerId = decoded->id;
      d.inkLevel = reading.ink;
      d.paperLevel = reading.paper;
      const SlotReading check = readSlots(image, d.markerToImage);
      const auto recheck = check.valid ? marker::decodeSlots(check.slots) : std::nullopt;
      if (!recheck || recheck->quarterTurns != 0 || recheck->id != decoded->id) {
        d.status = "unreadable";
        d.message = "the ID decodes differently after reordering the corners";
      } else if (reading.paper >= options.saturationLevel - 0.5) {
        d.status = "saturated";
        d.message = "the marker's white areas are clipped at the full-scale value";
      } else if (options.expectedId && *options.expectedId != d.markerId) {
        d.status = "wrong_id";
        d.message = "found marker " + std::to_string(d.markerId) + ", expected " + std::to_string(*options.expectedId);
      } else {
        d.status = "ok";
      }
      const bool better = statusRank(d.status) > statusRank(best.status) ||
                          (d.status == best.status && d.status == "ok" && minSide > 0 &&
                           cv::norm(d.cornersPx[0] - d.cornersPx[2]) > cv::norm(best.cornersPx[0] - best.cornersPx[2]));
      if (better) best = d;
    }
  } catch (const cv::Exception& e) {
    best = Detection{};
    best.status = "unreadable";
    best.message = std::string("OpenCV failed during detection: ") + e.what();
  }
  return best;
}

}  // namespace blurmatch::estimation

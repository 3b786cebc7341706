#include "render/frame_levels.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "marker/marker_spec.h"

namespace blurmatch::render {
namespace {

enum class Plateau { kNone, kInk, kPaper };

// Mean and standard deviation after two rounds of 3-sigma clipping.
void clippedStats(std::vector<double> v, double& mean, double& sd) {
  mean = 0;
  sd = 0;
  for (int round = 0; round < 3 && !v.empty(); ++round) {
    double s = 0, s2 = 0;
    for (double x : v) s += x;
    mean = s / v.size();
    for (double x : v) s2 += (x - mean) * (x - mean);
    sd = std::sqrt(s2 / std::max<size_t>(1, v.size() - 1));
    if (round == 2 || sd == 0) break;
    std::vector<double> kept;
    for (double x : v)
      if (std::abs(x - mean) <= 3 * sd) kept.push_back(x);
    v.swap(kept);
  }
}

}  // namespace

SiteMask bayerSites(BayerPattern pattern, int channel) {
  // The channels of the top-left 2 x 2 block, row by row.
  std::array<int, 4> block{0, 1, 1, 2};
  switch (pattern) {
    case BayerPattern::kRG: block = {0, 1, 1, 2}; break;
    case BayerPattern::kGR: block = {1, 0, 2, 1}; break;
    case BayerPattern::kGB: block = {1, 2, 0, 1}; break;
    case BayerPattern::kBG: block = {2, 1, 1, 0}; break;
    case BayerPattern::kNone: return {true, true, true, true};
  }
  SiteMask m{};
  for (size_t i = 0; i < 4; ++i) m[i] = block[i] == channel;
  return m;
}

namespace {

Expected<MarkerLevels> measureLevelsOn(const cv::Mat& frame, const std::array<cv::Point2d, 4>& cornersPx,
                                       double blurRadiusPx, const SiteMask* sites) {
  if (frame.empty() || (frame.type() != CV_8UC1 && frame.type() != CV_16UC1 && frame.type() != CV_32FC1))
    return invalidArgument("measureMarkerLevels: expected a CV_8UC1, CV_16UC1 or CV_32FC1 frame");
  const auto unit = marker::cornersUnit();
  std::vector<cv::Point2f> src, dst;
  double side = 0;
  for (int i = 0; i < 4; ++i) {
    src.emplace_back(static_cast<float>(unit[i].x), static_cast<float>(unit[i].y));
    dst.emplace_back(static_cast<float>(cornersPx[i].x), static_cast<float>(cornersPx[i].y));
    side += cv::norm(cornersPx[i] - cornersPx[(i + 1) % 4]) / 4.0;
  }
  if (!(side > 4)) return invalidArgument("measureMarkerLevels: the marker's corners span less than 4 px");
  const cv::Matx33d toPx = cv::getPerspectiveTransform(src, dst);
  const cv::Matx33d toMarker = toPx.inv();
  const double m = (blurRadiusPx + 1.5) / side;  // margin from every edge, marker units
  const double q = marker::kQuietHalfSide, b = marker::kBodyHalfSide;
  auto classify = [&](double x, double y) {
    const double c = std::max(std::abs(x), std::abs(y));
    if (c >= b + m && c <= q - m) return Plateau::kPaper;
    if (c > b - m) return Plateau::kNone;
    const double r = std::hypot(x, y);
    if (r < marker::kDiskRadius + m) return Plateau::kNone;
    if (std::abs(r - marker::kSlotCircleRadius) < marker::kDotRadius + m) return Plateau::kNone;
    return Plateau::kInk;
  };
  // The pixels of the quiet zone's bounding box.
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (double sx : {-q, q})
    for (double sy : {-q, q}) {
      const cv::Vec3d p = toPx * cv::Vec3d(sx, sy, 1);
      x0 = std::min(x0, p[0] / p[2]);
      x1 = std::max(x1, p[0] / p[2]);
      y0 = std::min(y0, p[1] / p[2]);
      y1 = std::max(y1, p[1] / p[2]);
    }
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0))), iy0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int ix1 = std::min(frame.cols - 2, static_cast<int>(std::ceil(x1)));
  const int iy1 = std::min(frame.rows - 1, static_cast<int>(std::ceil(y1)));
  cv::Mat f;
  frame.convertTo(f, CV_64F);
  std::vector<double> ink, paper, inkDiff, paperDiff;
  for (int y = iy0; y <= iy1; ++y) {
    const double* row = f.ptr<double>(y);
    Plateau prev = Plateau::kNone;
    if (!sites) {
      for (int x = ix0; x <= ix1 + 1 && x < frame.cols; ++x) {
        const cv::Vec3d p = toMarker * cv::Vec3d(x, y, 1);
        const Plateau here = classify(p[0] / p[2], p[1] / p[2]);
        if (here == Plateau::kInk) ink.push_back(row[x]);
        if (here == Plateau::kPaper) paper.push_back(row[x]);
        if (x > ix0 && here != Plateau::kNone && here == prev)
          (here == Plateau::kInk ? inkDiff : paperDiff).push_back(row[x] - row[x - 1]);
        prev = here;
      }
      continue;
    }
    // One channel's sites: every other pixel of the row (or none).
    int x = ix0;
    while (x <= ix1 + 1 && x < frame.cols && !onSite(*sites, x, y)) ++x;
    if (x > ix0 + 1) continue;  // no site of this channel in the row
    const bool both = onSite(*sites, x + 1, y);  // a mask of every pixel
    for (int first = x; x <= ix1 + 1 && x < frame.cols; x += both ? 1 : 2) {
      const cv::Vec3d p = toMarker * cv::Vec3d(x, y, 1);
      const Plateau here = classify(p[0] / p[2], p[1] / p[2]);
      if (here == Plateau::kInk) ink.push_back(row[x]);
      if (here == Plateau::kPaper) paper.push_back(row[x]);
      const int step = both ? 1 : 2;
      if (x > first && here != Plateau::kNone && here == prev)
        (here == Plateau::kInk ? inkDiff : paperDiff).push_back(row[x] - row[x - step]);
      prev = here;
    }
  }
  if (ink.size() < 20 || paper.size() < 20 || inkDiff.size() < 10 || paperDiff.size() < 10)
    return unavailable("the marker's flat plateaus are too small to measure its levels (" + std::to_string(ink.size()) +
                       " ink and " + std::to_string(paper.size()) + " paper pixels; blur " +
                       std::to_string(blurRadiusPx) + " px, side " + std::to_string(side) + " px)");
  MarkerLevels out;
  double sd = 0, meanDiff = 0, sdDiff = 0;
  clippedStats(ink, out.levels.inkLevel, sd);
  clippedStats(paper, out.levels.paperLevel, sd);
  clippedStats(inkDiff, meanDiff, sdDiff);
  out.inkSigma = sdDiff / std::sqrt(2.0);
  clippedStats(paperDiff, meanDiff, sdDiff);
  out.paperSigma = sdDiff / std::sqrt(2.0);
  out.inkPixels = static_cast<int>(ink.size());
  out.paperPixels = static_cast<int>(paper.size());
  return out;
}

}  // namespace

Expected<MarkerLevels> measureMarkerLevels(const cv::Mat& frame, const std::array<cv::Point2d, 4>& cornersPx,
                                           double blurRadiusPx) {
  return measureLevelsOn(frame, cornersPx, blurRadiusPx, nullptr);
}

Expected<MarkerLevels> measureMarkerLevels(const cv::Mat& frame, const std::array<cv::Point2d, 4>& cornersPx,
                                           double blurRadiusPx, const SiteMask& sites) {
  return measureLevelsOn(frame, cornersPx, blurRadiusPx, &sites);
}

namespace {

void addNoiseOn(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                cv::Mat& frame, const SiteMask* sites) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double ink = levels.levels.inkLevel, paper = levels.levels.paperLevel;
  const double vi = levels.inkSigma * levels.inkSigma, vp = levels.paperSigma * levels.paperSigma;
  const double span = paper - ink;
  const cv::Rect visible = layerBox & cv::Rect(0, 0, frame.cols, frame.rows);
  for (int y = visible.y; y < visible.y + visible.height; ++y) {
    const cv::Vec2f* src = layer.ptr<cv::Vec2f>(y - layerBox.y);
    float* dst = frame.ptr<float>(y);
    for (int x = visible.x; x < visible.x + visible.width; ++x) {
      if (sites && !onSite(*sites, x, y)) continue;
      const cv::Vec2f s = src[x - layerBox.x];
      if (s[1] <= 1e-6f) continue;
      const double level = s[0] / s[1];
      const double w = span != 0 ? (level - ink) / span : 0.5;
      const double var = std::max(0.0, vi + (vp - vi) * w);
      dst[x] += static_cast<float>(s[1] * std::sqrt(var) * normal(rng));
    }
  }
}

}  // namespace

void addMatchedNoise(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                     cv::Mat& frame) {
  addNoiseOn(layer, layerBox, levels, seed, frame, nullptr);
}

void addMatchedNoise(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                     cv::Mat& frame, const SiteMask& sites) {
  addNoiseOn(layer, layerBox, levels, seed, frame, &sites);
}

}  // namespace blurmatch::render

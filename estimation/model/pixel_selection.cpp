#include "estimation/model/pixel_selection.h"

#include <algorithm>
#include <cmath>

namespace blurmatch::estimation::model {
namespace {

constexpr int8_t kExcluded = 100;

double pixelAt(const cv::Mat& im, int u, int v) {
  return im.depth() == CV_8U ? im.at<uint8_t>(v, u) : im.at<uint16_t>(v, u);
}

// Squared distance (marker units) from (along, across) to the segment from
// (-h, at) to (h, at) of a side parallel to an axis.
double sideDistance2(double along, double across, double h, double at) {
  const double a = std::max(0.0, std::abs(along) - h), b = across - at;
  return a * a + b * b;
}

}  // namespace

FramePixels selectPixels(const cv::Mat& image, const ModelCamera& cam, const std::array<double, 6>& pose,
                         double reachPx, const SelectionOptions& options) {
  FramePixels out;
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1)) return out;
  const double band = std::max(0.0, reachPx) + 0.71 + options.extraPx;
  // The pose's plane map once; each pixel is then a few multiplications.
  double R[9], H[9];
  ceres::AngleAxisToRotationMatrix(pose.data(), ceres::RowMajorAdapter3x3(R));
  if (!ForwardModel::planeMap(cam, R, pose.data() + 3, H)) return out;
  const bool undistort = cam.distorted();
  auto rayOf = [&](double u, double v, ForwardModel::PixelRay<double>& ray) {
    double x, y, D[4];
    ForwardModel::undistortPixel(cam, cam.distortion.data(), undistort, u, v, x, y, D);
    return ForwardModel::rayThrough(H, x, y, D, ray);
  };
  // Bounding box of the quiet zone. Without distortion, that of its four
  // corners' images (a square's image is a quadrilateral) when all are in front
  // of the camera; else scan the image for pixels whose ray lands in it (exact
  // under distortion), from a coarse grid.
  int u0 = image.cols, u1 = -1, v0 = image.rows, v1 = -1;
  bool cornersSeen = !undistort;
  for (int k = 0; k < 4 && cornersSeen; ++k) {
    const double q = marker::kQuietHalfSide, mx = (k & 1) ? q : -q, my = (k & 2) ? q : -q;
    // Camera point: R [S mx, S my, 0] + t.
    const double S = cam.markerSizeM;
    const double x = S * (R[0] * mx + R[1] * my) + pose[3], y = S * (R[3] * mx + R[4] * my) + pose[4],
                 z = S * (R[6] * mx + R[7] * my) + pose[5];
    if (!(z > 1e-9)) {
      cornersSeen = false;
      break;
    }
    // Clamped before the conversion (a corner near the camera's plane projects far out).
    const double u = std::clamp(cam.fx * x / z + cam.cx, -1e6, 1e6), v = std::clamp(cam.fy * y / z + cam.cy, -1e6, 1e6);
    u0 = std::min(u0, static_cast<int>(std::floor(u))), u1 = std::max(u1, static_cast<int>(std::ceil(u)));
    v0 = std::min(v0, static_cast<int>(std::floor(v))), v1 = std::max(v1, static_cast<int>(std::ceil(v)));
  }
  if (!cornersSeen) {
    u0 = image.cols, u1 = -1, v0 = image.rows, v1 = -1;
    for (int v = 0; v < image.rows; v += 4)
      for (int u = 0; u < image.cols; u += 4) {
        ForwardModel::PixelRay<double> ray;
        if (!rayOf(u, v, ray)) continue;
        if (std::max(std::abs(ray.mx), std::abs(ray.my)) < marker::kQuietHalfSide) {
          u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
        }
      }
  }
  if (u1 < 0 || v1 < 0 || u0 >= image.cols || v0 >= image.rows) return out;
  u0 = std::max(1, u0 - 4), v0 = std::max(1, v0 - 4), u1 = std::min(image.cols - 2, u1 + 4),
  v1 = std::min(image.rows - 2, v1 + 4);
  const auto slots = marker::slotsForId(cam.markerId);
  std::vector<marker::Point2> dots;
  for (int k = 0; k < marker::kSlotCount; ++k)
    if (slots[k]) dots.push_back(marker::slotCentre(k));
  const double fs = cam.fullScale;
  cv::Mat kinds(v1 - v0 + 1, u1 - u0 + 1, CV_8SC1, cv::Scalar(kExcluded));
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      ForwardModel::PixelRay<double> ray;
      if (!rayOf(u, v, ray)) continue;
      const double mx = ray.mx, my = ray.my;
      // Marker units per pixel, the larger of the two axes' scales (a generous band).
      // Distances are compared squared (this loop sees every pixel of the quiet zone).
      const double unitsPerPx = std::sqrt(std::max(ray.J[0] * ray.J[0] + ray.J[2] * ray.J[2],
                                                   ray.J[1] * ray.J[1] + ray.J[3] * ray.J[3]));
      const double bandUnits = band * unitsPerPx, band2 = bandUnits * bandUnits;
      const double m = std::max(std::abs(mx), std::abs(my));
      if (m > marker::kQuietHalfSide - bandUnits) continue;  // quiet zone's border or beyond
      // Within the band of a dot's rim, or inside the dot: closer than its radius plus the band.
      const double dotReach2 = (marker::kDotRadius + bandUnits) * (marker::kDotRadius + bandUnits);
      bool nearDot = false;
      for (const auto& c : dots)
        nearDot = nearDot || (mx - c.x) * (mx - c.x) + (my - c.y) * (my - c.y) < dotReach2;
      if (nearDot) continue;
      const double h = marker::kBodyHalfSide;
      const double rho2 = mx * mx + my * my;
      const double diskIn = std::max(0.0, marker::kDiskRadius - bandUnits), diskOut = marker::kDiskRadius + bandUnits;
      const bool near[5] = {sideDistance2(mx, my, h, h) < band2, sideDistance2(my, mx, h, h) < band2,
                            sideDistance2(mx, my, h, -h) < band2, sideDistance2(my, mx, h, -h) < band2,
                            (diskIn <= 0 || rho2 > diskIn * diskIn) && rho2 < diskOut * diskOut};
      int nearCount = 0, which = -1;
      for (int i = 0; i < 5; ++i)
        if (near[i]) ++nearCount, which = i;
      if (nearCount > 1) continue;
      const double value = pixelAt(image, u, v);
      if (value >= fs) continue;
      int8_t kind;
      if (nearCount == 1) {
        kind = static_cast<int8_t>(which);
      } else {
        // marker::paintAt, knowing that the pixel is in no dot: ink on the body outside the disk.
        const bool ink = std::abs(mx) <= h && std::abs(my) <= h && rho2 > marker::kDiskRadius * marker::kDiskRadius;
        kind = ink ? int8_t(PixelKind::kInk) : int8_t(PixelKind::kPaper);
      }
      kinds.at<int8_t>(v - v0, u - u0) = kind;
    }
  double sums[2][3] = {};  // ink, paper: pairs, sum of means, sum of squared differences
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const int8_t k = kinds.at<int8_t>(v - v0, u - u0);
      if (k == kExcluded) continue;
      const auto kind = static_cast<PixelKind>(k);
      const bool plateau = kind == PixelKind::kInk || kind == PixelKind::kPaper;
      const double value = pixelAt(image, u, v);
      if (plateau && v < v1 && kinds.at<int8_t>(v + 1 - v0, u - u0) == k) {
        const double below = pixelAt(image, u, v + 1);
        double* s = sums[kind == PixelKind::kInk ? 0 : 1];
        s[0] += 1, s[1] += 0.5 * (value + below), s[2] += (value - below) * (value - below);
      }
      if (plateau && (u % options.plateauStride != 0 || v % options.plateauStride != 0)) continue;
      out.pixels.push_back({u, v, kind, value, 1.0});
    }
  PlateauNoise* targets[2] = {&out.ink, &out.paper};
  for (int i = 0; i < 2; ++i)
    if (sums[i][0] > 0) {
      targets[i]->pairs = static_cast<int>(sums[i][0]);
      targets[i]->meanDn = sums[i][1] / sums[i][0];
      targets[i]->varianceDn2 = sums[i][2] / (2 * sums[i][0]);
    }
  return out;
}

}  // namespace blurmatch::estimation::model

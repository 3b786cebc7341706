#include "hw_sim/peer_markers.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "hw_sim/psf_kernel.h"

namespace blurmatch::hwsim {
namespace {

// Albedo and a lower bound of the distance to the nearest colour boundary, in
// marker units (side of the grid = 1, centred, y up).
class GridPainter {
 public:
  explicit GridPainter(const GridMarker& m)
      : m_(m), n_(m.cells), cell_(1.0 / m.cells), outer_(0.5 + m.quietCells * (1.0 / m.cells)) {}

  double albedo(double x, double y) const {
    const double ax = std::abs(x), ay = std::abs(y);
    if (ax > outer_ || ay > outer_) return m_.backgroundAlbedo;
    if (ax >= 0.5 || ay >= 0.5) return m_.paperAlbedo;
    const int col = std::clamp(static_cast<int>((x + 0.5) * n_), 0, n_ - 1);
    const int row = std::clamp(static_cast<int>((0.5 - y) * n_), 0, n_ - 1);
    return m_.white[static_cast<size_t>(row * n_ + col)] ? m_.paperAlbedo : m_.inkAlbedo;
  }

  // Every boundary lies on a line of the cell lattice (extended over the quiet
  // zone, whose border is on it too): the distance to the nearest lattice line
  // is a lower bound. Beyond the quiet zone, the max-norm distance to it.
  double edgeDistance(double x, double y) const {
    const double m = std::max(std::abs(x), std::abs(y));
    if (m > outer_) return m - outer_;
    auto lineDist = [&](double v) {
      const double f = (v + outer_) / cell_;
      const double frac = f - std::floor(f);
      return std::min(frac, 1.0 - frac) * cell_;
    };
    return std::min(lineDist(x), lineDist(y));
  }

  double outer() const { return outer_; }

 private:
  const GridMarker& m_;
  int n_;
  double cell_, outer_;
};

int apertureRadiusFor(const PsfShape& s, int S) {
  const double sigmaC = s.gaussianSigmaPx * S;
  const int gaussHalf = sigmaC > 0.0 ? static_cast<int>(std::ceil(4.0 * sigmaC)) : 0;
  const int half = static_cast<int>(std::ceil(s.rPx * S + s.lPx * S)) + 1 + gaussHalf;
  return (half + 2 * S - 2) / S;
}

}  // namespace

Expected<GridMarker> gridMarkerFromImage(const cv::Mat& img, double sizeM) {
  if (img.empty() || img.type() != CV_8UC1 || img.rows != img.cols)
    return invalidArgument("peer marker: the cell image must be a non-empty square CV_8UC1 image");
  if (!(sizeM > 0)) return invalidArgument("peer marker: size must be positive");
  GridMarker m;
  m.cells = img.rows;
  m.sizeM = sizeM;
  m.white.resize(static_cast<size_t>(m.cells) * m.cells);
  for (int r = 0; r < m.cells; ++r)
    for (int c = 0; c < m.cells; ++c) m.white[static_cast<size_t>(r * m.cells + c)] = img.at<uint8_t>(r, c) > 127;
  return m;
}

std::array<Vec2, 4> gridCornersUnit() { return {Vec2{-0.5, 0.5}, Vec2{0.5, 0.5}, Vec2{0.5, -0.5}, Vec2{-0.5, -0.5}}; }

Expected<cv::Mat> renderGridMarkerOptical(const PinholeCamera& cam, const GridMarker& marker,
                                          const OpticalFrame& frame, const RenderSettings& settings) {
  const int S = settings.samplesPerPx, E = settings.edgeSubsamples;
  if (S < 1 || E < 1) return invalidArgument("peer render: samples per pixel and edge subsamples must be >= 1");
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0))
    return invalidArgument("peer render: camera size and focal lengths must be positive");
  if (cam.hasDistortion()) return invalidArgument("peer render: the camera must have no distortion");
  if (frame.defocusFocusM) return invalidArgument("peer render: defocus_gradient is not supported");
  if (marker.cells < 1 || marker.white.size() != static_cast<size_t>(marker.cells) * marker.cells ||
      marker.quietCells < 0 || !(marker.sizeM > 0))
    return invalidArgument("peer render: malformed grid marker");
  const PlanePose pose = PlanePose::fromRvecTvec(frame.rvec, frame.tvec, marker.sizeM);
  const GridPainter painter(marker);
  const double bg = marker.backgroundAlbedo;

  const double q = painter.outer();
  double minU = std::numeric_limits<double>::infinity(), maxU = -minU, minV = minU, maxV = -minU;
  for (int i = 0; i < 4; ++i) {
    const double x = (i == 0 || i == 3) ? -q : q, y = i < 2 ? q : -q;
    const auto pc = pose.toCamera(x, y);
    Vec2 px;
    if (!cam.project(pc, px)) return invalidArgument("peer render: the quiet zone is not entirely in front of the camera");
    minU = std::min(minU, px.x), maxU = std::max(maxU, px.x);
    minV = std::min(minV, px.y), maxV = std::max(maxV, px.y);
  }
  BM_ASSIGN_OR_RETURN(FinePsf psf, buildFinePsf(frame.psf, S));
  const ApertureKernel k = makeApertureKernel(psf);
  const int R = k.radius;
  const int Rb = std::max(R, apertureRadiusFor(frame.psf, S));

  cv::Mat out(cam.height, cam.width, CV_64FC1, cv::Scalar(bg));
  const int x0 = std::max(static_cast<int>(std::floor(minU)) - 1, -Rb);
  const int x1 = std::min(static_cast<int>(std::ceil(maxU)) + 1, cam.width - 1 + Rb);
  const int y0 = std::max(static_cast<int>(std::floor(minV)) - 1, -Rb);
  const int y1 = std::min(static_cast<int>(std::ceil(maxV)) + 1, cam.height - 1 + Rb);
  if (x0 > x1 || y0 > y1) return out;
  const int ax0 = x0 - Rb, ay0 = y0 - Rb;
  const int aw = x1 - x0 + 1 + 2 * Rb, ah = y1 - y0 + 1 + 2 * Rb;
  std::vector<double> acc(static_cast<size_t>(aw) * ah, 0.0);
  std::vector<float> fine(static_cast<size_t>(S) * S);
  const double invS = 1.0 / S, invSE = 1.0 / (S * E), inv2 = 1.0 / (E * E);
  auto markerAt = [&](double u, double v, double& mx, double& my) {
    double mz;
    return pose.intersect((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, mx, my, mz);
  };

  for (int qy = y0; qy <= y1; ++qy) {
    for (int qx = x0; qx <= x1; ++qx) {
      double cxm, cym, lx, ly, rx, ry, ux, uy, dx, dy;
      if (!markerAt(qx, qy, cxm, cym)) continue;
      // Marker units per pixel from central differences (the plane is in front:
      // the neighbours' rays hit it too).
      if (!markerAt(qx - 1, qy, lx, ly) || !markerAt(qx + 1, qy, rx, ry) || !markerAt(qx, qy - 1, ux, uy) ||
          !markerAt(qx, qy + 1, dx, dy))
        continue;
      const double scale = 0.5 * (std::hypot(rx - lx, ry - ly) + std::hypot(dx - ux, dy - uy));
      if (painter.edgeDistance(cxm, cym) > scale) {
        const double v = painter.albedo(cxm, cym) - bg;
        if (v == 0.0) continue;
        k.scatterUniform(v, qx, qy, acc.data(), ax0, ay0, aw);
        continue;
      }
      const double cellScale = scale * invS;
      for (int ay = 0; ay < S; ++ay) {
        for (int ax = 0; ax < S; ++ax) {
          const double u = qx - 0.5 + (ax + 0.5) * invS, v = qy - 0.5 + (ay + 0.5) * invS;
          double mx, my, value;
          if (!markerAt(u, v, mx, my)) {
            value = bg;
          } else if (painter.edgeDistance(mx, my) > cellScale) {
            value = painter.albedo(mx, my);
          } else {
            double sum = 0.0;
            for (int sy = 0; sy < E; ++sy) {
              const double dv = (sy + 0.5) * invSE - 0.5 * invS;
              for (int sx = 0; sx < E; ++sx) {
                const double du = (sx + 0.5) * invSE - 0.5 * invS;
                double sxm, sym;
                sum += markerAt(u + du, v + dv, sxm, sym) ? painter.albedo(sxm, sym) : bg;
              }
            }
            value = sum * inv2;
          }
          fine[static_cast<size_t>(ay * S + ax)] = static_cast<float>(value - bg);
        }
      }
      k.scatterFineCells(fine.data(), qx, qy, acc.data(), ax0, ay0, aw);
    }
  }
  addAccumulator(acc, ax0, ay0, aw, ah, out);
  return out;
}

}  // namespace blurmatch::hwsim

#include "hw_sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "config/limits.h"
#include "marker/marker_spec.h"

namespace blurmatch::hwsim {

PlanePose PlanePose::fromRvecTvec(const std::array<double, 3>& rvec, const std::array<double, 3>& tvec,
                                  double sizeM) {
  cv::Mat rv(3, 1, CV_64F), rm;
  for (int i = 0; i < 3; ++i) rv.at<double>(i) = rvec[static_cast<size_t>(i)];
  cv::Rodrigues(rv, rm);
  PlanePose p;
  for (int i = 0; i < 9; ++i) p.R[static_cast<size_t>(i)] = rm.at<double>(i / 3, i % 3);
  p.t = tvec;
  p.sizeM = sizeM;
  return p;
}

std::array<double, 3> PlanePose::toCamera(double x, double y) const {
  const double X = x * sizeM, Y = y * sizeM;
  return {R[0] * X + R[1] * Y + t[0], R[3] * X + R[4] * Y + t[1], R[6] * X + R[7] * Y + t[2]};
}

double defocusRadiusAtDepth(double rCentrePx, double focusM, double centreDepthM, double depthM) {
  const double ref = std::abs(1.0 / focusM - 1.0 / centreDepthM);
  if (rCentrePx == 0.0) return 0.0;
  return rCentrePx * std::abs(1.0 / focusM - 1.0 / depthM) / ref;
}

namespace {

// Kernel radius (pixels) that buildFinePsf + makeApertureKernel give for a shape.
int apertureRadiusFor(const PsfShape& s, int S) {
  const double sigmaC = s.gaussianSigmaPx * S;
  const int gaussHalf = sigmaC > 0.0 ? static_cast<int>(std::ceil(4.0 * sigmaC)) : 0;
  const int half = static_cast<int>(std::ceil(s.rPx * S + s.lPx * S)) + 1 + gaussHalf;
  return (half + 2 * S - 2) / S;
}

struct LatticePoint {
  double nx = 0, ny = 0;  // undistorted normalized coordinates of the pixel centre
  double x = 0, y = 0;    // marker units
  double z = 0;           // depth
  bool valid = false;
};

}  // namespace

namespace {

// What a frame's render covers, before any of it is done: the projected quiet
// zone, the depths, the defocus range and the kernel's reach. Shared by the
// renderer and its cost estimate, so the two never disagree on the geometry.
struct RenderPlan {
  double minU = 0, maxU = 0, minV = 0, maxV = 0;
  double minDepth = 0, maxDepth = 0, zc = 0;
  double longestSidePx = 0;  // the longest side of the projected quiet zone
  bool gradient = false;
  double rMin = 0, rMax = 0;  // defocus radii the kernels span (rMax with a bin's margin)
  int Rb = 0;                 // kernel radius, pixels, at rMax
  int x0 = 0, x1 = -1, y0 = 0, y1 = -1;
};

Expected<RenderPlan> planRender(const PinholeCamera& cam, const MarkerLook& look, const OpticalFrame& frame,
                                const RenderSettings& settings) {
  const int S = settings.samplesPerPx, E = settings.edgeSubsamples;
  if (S < 1 || E < 1) return invalidArgument("render: samples per pixel and edge subsamples must be >= 1");
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0))
    return invalidArgument("render: camera size and focal lengths must be positive");
  if (!(look.sizeM > 0)) return invalidArgument("render: marker size must be positive");
  const PlanePose pose = PlanePose::fromRvecTvec(frame.rvec, frame.tvec, look.sizeM);
  RenderPlan p;
  // The projected quiet zone, densely sampled along its border (straight sides
  // bend under distortion), gives the source rectangle.
  const double q = marker::kQuietHalfSide;
  double minU = std::numeric_limits<double>::infinity(), maxU = -minU, minV = minU, maxV = -minU;
  double minDepth = minU, maxDepth = -minU;
  constexpr int kBorderSamples = 128;
  for (int side = 0; side < 4; ++side) {
    double sideLength = 0;
    Vec2 prev{};
    for (int i = 0; i <= kBorderSamples; ++i) {
      const double s = -q + 2.0 * q * i / kBorderSamples;
      const double x = side == 0 ? s : side == 1 ? q : side == 2 ? -s : -q;
      const double y = side == 0 ? q : side == 1 ? -s : side == 2 ? -q : s;
      const auto pc = pose.toCamera(x, y);
      Vec2 px;
      if (!cam.project(pc, px))
        return invalidArgument("render: the marker's quiet zone is not entirely in front of the camera (depth " +
                               std::to_string(pc[2]) + " m)");
      if (i > 0) sideLength += std::hypot(px.x - prev.x, px.y - prev.y);
      prev = px;
      minU = std::min(minU, px.x), maxU = std::max(maxU, px.x);
      minV = std::min(minV, px.y), maxV = std::max(maxV, px.y);
      minDepth = std::min(minDepth, pc[2]), maxDepth = std::max(maxDepth, pc[2]);
    }
    p.longestSidePx = std::max(p.longestSidePx, sideLength);
  }
  p.minU = minU, p.maxU = maxU, p.minV = minV, p.maxV = maxV;
  p.minDepth = minDepth, p.maxDepth = maxDepth;
  const double zc = pose.toCamera(0, 0)[2];
  p.zc = zc;

  // Defocus radius range and the kernel bins.
  p.gradient = frame.defocusFocusM.has_value() && frame.psf.rPx > 0.0;
  double rMax = frame.psf.rPx;
  p.rMin = frame.psf.rPx;
  if (p.gradient) {
    const double wf = *frame.defocusFocusM;
    if (!(wf > 0)) return invalidArgument("render: defocus_gradient focus_m must be > 0");
    if (std::abs(1.0 / wf - 1.0 / zc) < 1e-9)
      return invalidArgument("render: defocus_gradient with the marker centre at the focus distance needs r_px = 0");
    const double rNear = defocusRadiusAtDepth(frame.psf.rPx, wf, zc, minDepth);
    const double rFar = defocusRadiusAtDepth(frame.psf.rPx, wf, zc, maxDepth);
    rMax = std::max(rNear, rFar);
    rMax = std::max(rMax, frame.psf.rPx) + settings.defocusBinPx;
    p.rMin = (wf >= minDepth && wf <= maxDepth) ? 0.0 : std::min({rNear, rFar, frame.psf.rPx});
  }
  p.rMax = rMax;
  PsfShape bound = frame.psf;
  bound.rPx = rMax;
  p.Rb = apertureRadiusFor(bound, S);
  p.x0 = std::max(static_cast<int>(std::floor(minU)) - 1, -p.Rb);
  p.x1 = std::min(static_cast<int>(std::ceil(maxU)) + 1, cam.width - 1 + p.Rb);
  p.y0 = std::max(static_cast<int>(std::floor(minV)) - 1, -p.Rb);
  p.y1 = std::min(static_cast<int>(std::ceil(maxV)) + 1, cam.height - 1 + p.Rb);
  return p;
}

}  // namespace

namespace {

// A frame's aperture kernels by defocus bin (bin 0 alone without a gradient),
// each built when first asked for.
class KernelBins {
 public:
  KernelBins(const OpticalFrame& frame, const RenderSettings& settings, bool gradient)
      : frame_(frame), settings_(settings), gradient_(gradient) {}
  Expected<const ApertureKernel*> at(int bin) {
    auto it = kernels_.find(bin);
    if (it != kernels_.end()) return &it->second;
    PsfShape s = frame_.psf;
    if (gradient_) s.rPx = std::max(0.0, frame_.psf.rPx + bin * settings_.defocusBinPx);
    BM_ASSIGN_OR_RETURN(FinePsf psf, buildFinePsf(s, settings_.samplesPerPx));
    auto [ins, ok] = kernels_.emplace(bin, makeApertureKernel(psf));
    (void)ok;
    return &ins->second;
  }

 private:
  const OpticalFrame& frame_;
  const RenderSettings& settings_;
  bool gradient_;
  std::map<int, ApertureKernel> kernels_;
};

// The lattice (lw x lh points) and the accumulator of the plan's source
// rectangle must fit the render memory budget (docs/input-limits.md).
Status checkRenderMemory(const RenderPlan& plan, int lw, int lh) {
  const int x0 = plan.x0, x1 = plan.x1, y0 = plan.y0, y1 = plan.y1, Rb = plan.Rb;
  const int Rb2 = 2 * Rb;
  const int64_t bytes = int64_t(lw) * lh * int64_t(sizeof(LatticePoint)) +
                        int64_t(x1 - x0 + 1 + Rb2) * int64_t(y1 - y0 + 1 + Rb2) * 8;
  if (bytes > limits::kRenderMemoryBytes)
    return invalidArgument("render: the marker covers " + std::to_string(x1 - x0 + 1) + "x" +
                           std::to_string(y1 - y0 + 1) + " px with a blur kernel of radius " + std::to_string(Rb) +
                           " fine samples; that would need " + std::to_string(bytes >> 20) + " MiB, beyond the " +
                           std::to_string(limits::kRenderMemoryBytes >> 20) + " MiB budget (docs/input-limits.md)");
  return Status::ok();
}

// The pixel centres over the source rectangle x0..x1, y0..y1 plus one pixel
// around, each undistorted (from its left neighbour's as the guess) and
// intersected with the marker's plane.
class PixelLattice {
 public:
  PixelLattice(const PinholeCamera& cam, const PlanePose& pose, int x0, int x1, int y0, int y1)
      : x0_(x0), y0_(y0), lw_(x1 - x0 + 3), lh_(y1 - y0 + 3), points_(static_cast<size_t>(lw_) * lh_) {
    for (int j = 0; j < lh_; ++j) {
      Vec2 guess{};
      bool haveGuess = false;
      for (int i = 0; i < lw_; ++i) {
        LatticePoint& p = points_[static_cast<size_t>(j * lw_ + i)];
        Vec2 n;
        cam.pixelToNormalized({static_cast<double>(x0 - 1 + i), static_cast<double>(y0 - 1 + j)}, n,
                              haveGuess ? &guess : nullptr);
        guess = n;
        haveGuess = true;
        p.nx = n.x, p.ny = n.y;
        p.valid = pose.intersect(n.x, n.y, p.x, p.y, p.z);
      }
    }
  }
  const LatticePoint& at(int px, int py) const {
    return points_[static_cast<size_t>((py - y0_ + 1) * lw_ + (px - x0_ + 1))];
  }
  // Marker units per pixel at pixel (qx, qy): the lengths of the two columns
  // of the pixel-to-marker Jacobian added (central differences; one-sided at
  // invalid neighbours), at least twice the pixel's half-diagonal.
  double markerScale(int qx, int qy) const {
    const LatticePoint& c = at(qx, qy);
    auto diff = [&](const LatticePoint& a, const LatticePoint& b, double span, double& dx, double& dy) {
      dx = (b.x - a.x) / span, dy = (b.y - a.y) / span;
    };
    double jux, juy, jvx, jvy;
    const LatticePoint &l = at(qx - 1, qy), &r = at(qx + 1, qy), &u = at(qx, qy - 1), &d = at(qx, qy + 1);
    if (l.valid && r.valid) diff(l, r, 2.0, jux, juy);
    else if (r.valid) diff(c, r, 1.0, jux, juy);
    else if (l.valid) diff(l, c, 1.0, jux, juy);
    else jux = juy = 1e9;
    if (u.valid && d.valid) diff(u, d, 2.0, jvx, jvy);
    else if (d.valid) diff(c, d, 1.0, jvx, jvy);
    else if (u.valid) diff(u, c, 1.0, jvx, jvy);
    else jvx = jvy = 1e9;
    return std::hypot(jux, juy) + std::hypot(jvx, jvy);
  }

 private:
  int x0_, y0_, lw_, lh_;
  std::vector<LatticePoint> points_;
};

// A pixel a boundary may cross, painted in S x S cells (less the background):
// a cell far from every boundary from its centre, one a boundary may cross
// from E x E samples through the affine undistortion inside the cell.
class BoundaryCells {
 public:
  BoundaryCells(const PinholeCamera& cam, const PlanePose& pose, const MarkerPainter& painter, double bg, int S,
                int E)
      : cam_(cam), pose_(pose), painter_(painter), bg_(bg), S_(S), E_(E), distorted_(cam.hasDistortion()),
        invS_(1.0 / S), invSE_(1.0 / (S * E)), inv2_(1.0 / (E * E)) {}

  // Pixel (qx, qy), its centre c, `scale` marker units per pixel: S x S values into `fine`.
  void paint(const LatticePoint& c, int qx, int qy, double scale, float* fine) const {
    const double cellScale = scale * invS_;
    for (int ay = 0; ay < S_; ++ay) {
      for (int ax = 0; ax < S_; ++ax) {
        const double u = qx - 0.5 + (ax + 0.5) * invS_, v = qy - 0.5 + (ay + 0.5) * invS_;
        Vec2 n;
        const Vec2 g{c.nx, c.ny};
        cam_.pixelToNormalized({u, v}, n, &g);
        double mx, my, mz;
        double value;
        if (!pose_.intersect(n.x, n.y, mx, my, mz)) {
          value = bg_;
        } else if (painter_.edgeDistance(mx, my) > cellScale) {
          value = painter_.albedo(mx, my);
        } else {
          value = subsampled(n);
        }
        fine[static_cast<size_t>(ay * S_ + ax)] = static_cast<float>(value - bg_);
      }
    }
  }

 private:
  // The cell around normalized point n, E x E samples: affine undistortion
  // inside the cell, d(normalized)/d(pixel).
  double subsampled(const Vec2& n) const {
    double a00 = 1.0 / cam_.fx, a01 = 0.0, a10 = 0.0, a11 = 1.0 / cam_.fy;
    if (distorted_) {
      const auto J = cam_.distortJacobian(n);
      const double det = J[0] * J[3] - J[1] * J[2];
      a00 = J[3] / det / cam_.fx, a01 = -J[1] / det / cam_.fy;
      a10 = -J[2] / det / cam_.fx, a11 = J[0] / det / cam_.fy;
    }
    double sum = 0.0;
    for (int sy = 0; sy < E_; ++sy) {
      const double dv = (sy + 0.5) * invSE_ - 0.5 * invS_;
      for (int sx = 0; sx < E_; ++sx) {
        const double du = (sx + 0.5) * invSE_ - 0.5 * invS_;
        const double nx = n.x + a00 * du + a01 * dv, ny = n.y + a10 * du + a11 * dv;
        double sxm, sym, szm;
        sum += pose_.intersect(nx, ny, sxm, sym, szm) ? painter_.albedo(sxm, sym) : bg_;
      }
    }
    return sum * inv2_;
  }

  const PinholeCamera& cam_;
  const PlanePose& pose_;
  const MarkerPainter& painter_;
  double bg_;
  int S_, E_;
  bool distorted_;
  double invS_, invSE_, inv2_;
};

}  // namespace

Expected<cv::Mat> renderOptical(const PinholeCamera& cam, const MarkerLook& look, const OpticalFrame& frame,
                                const RenderSettings& settings, const std::function<void(double fraction)>& progress) {
  BM_ASSIGN_OR_RETURN(const RenderPlan plan, planRender(cam, look, frame, settings));
  const int S = settings.samplesPerPx, E = settings.edgeSubsamples;
  const PlanePose pose = PlanePose::fromRvecTvec(frame.rvec, frame.tvec, look.sizeM);
  const MarkerPainter painter(look);
  const double bg = look.backgroundAlbedo;
  const int Rb = plan.Rb;

  // The kernels come first and may take a while (a wide blur at many samples per pixel).
  if (progress) progress(0.0);
  KernelBins kernels(frame, settings, plan.gradient);
  if (!plan.gradient) {
    auto k = kernels.at(0);
    if (!k) return k.status();
  }

  cv::Mat out(cam.height, cam.width, CV_64FC1, cv::Scalar(bg));
  const int x0 = plan.x0, x1 = plan.x1, y0 = plan.y0, y1 = plan.y1;
  if (x0 > x1 || y0 > y1) return out;
  BM_RETURN_IF_ERROR(checkRenderMemory(plan, x1 - x0 + 3, y1 - y0 + 3));
  const PixelLattice lattice(cam, pose, x0, x1, y0, y1);

  // Accumulator over the source rectangle grown by the kernel radius.
  const int ax0 = x0 - Rb, ay0 = y0 - Rb;
  const int aw = x1 - x0 + 1 + 2 * Rb, ah = y1 - y0 + 1 + 2 * Rb;
  std::vector<double> acc(static_cast<size_t>(aw) * ah, 0.0);
  const BoundaryCells boundary(cam, pose, painter, bg, S, E);
  std::vector<float> fine(static_cast<size_t>(S) * S);

  // Progress for a large frame (seconds of work): about every 2 % of its rows (0 was said before the kernels).
  const int progressRows = std::max(1, (y1 - y0 + 1) / 50);
  for (int qy = y0; qy <= y1; ++qy) {
    if (progress && qy > y0 && (qy - y0) % progressRows == 0) progress(static_cast<double>(qy - y0) / (y1 - y0 + 1));
    for (int qx = x0; qx <= x1; ++qx) {
      const LatticePoint& c = lattice.at(qx, qy);
      if (!c.valid) continue;
      const double scale = lattice.markerScale(qx, qy);  // >= twice the half-diagonal
      int bin = 0;
      if (plan.gradient) {
        const double r = defocusRadiusAtDepth(frame.psf.rPx, *frame.defocusFocusM, plan.zc, c.z);
        bin = static_cast<int>(std::lround((r - frame.psf.rPx) / settings.defocusBinPx));
      }
      BM_ASSIGN_OR_RETURN(const ApertureKernel* k, kernels.at(bin));
      // A pixel no boundary crosses: one value, spread by the kernel.
      if (painter.edgeDistance(c.x, c.y) > scale) {
        const double v = painter.albedo(c.x, c.y) - bg;
        if (v == 0.0) continue;
        (*k).scatterUniform(v, qx, qy, acc.data(), ax0, ay0, aw);
        continue;
      }
      // A boundary may cross this pixel: S x S cells, E x E samples where needed.
      boundary.paint(c, qx, qy, scale, fine.data());
      (*k).scatterFineCells(fine.data(), qx, qy, acc.data(), ax0, ay0, aw);
    }
  }

  addAccumulator(acc, ax0, ay0, aw, ah, out);
  return out;
}

namespace {

// The reference machine's rates (one core of a 2-core AMD EPYC VM, the release
// build), per elementary step of each part of the renderer; measured on the
// scenes of tests/unit/test_hwsim_cost.cpp and a few heavier ones.
constexpr double kSecPerLatticePoint = 60e-9;    // one pixel centre undistorted and intersected
constexpr double kSecPerUniformTap = 0.45e-9;     // scatterUniform: one kernel weight
constexpr double kSecPerCell = 40e-9;             // one fine cell undistorted, intersected, painted
constexpr double kSecPerSubsample = 8e-9;         // one of a boundary cell's E x E samples
constexpr double kSecPerFineTap = 0.65e-9;        // scatterFineCells: one fine cell times one kernel weight
constexpr double kSecPerPsfCell = 3e-9;           // buildFinePsf: one disk position times one cell
constexpr double kSecPerKernelStep = 1.5e-9;      // the Gaussian's and the aperture's box sums

// CPU seconds to build one kernel of radius r (the disk swept, the Gaussian,
// the pixel aperture's box sums).
double kernelSeconds(double rPx, const PsfShape& shape, int S) {
  const double rC = rPx * S, lC = shape.lPx * S, sigmaC = shape.gaussianSigmaPx * S;
  const double gaussHalf = sigmaC > 0.0 ? std::ceil(4.0 * sigmaC) : 0.0;
  const double half = std::ceil(rC + lC) + 1 + gaussHalf;
  const double n = 2 * half + 1;
  double psf = 0;
  if (rC > 0) {
    const double positions = lC > 0.0 ? std::max(2.0, std::ceil(4.0 * lC)) : 1.0;
    psf = positions * (2 * rC + 2) * (2 * rC + 2) * kSecPerPsfCell;
  } else if (lC > 0) {
    psf = (2 * lC + 3) * (2 * lC + 3) * kSecPerPsfCell;
  }
  const double gauss = gaussHalf > 0 ? 2.0 * n * n * (2 * gaussHalf + 1) * kSecPerKernelStep : 0.0;
  const double R = std::ceil((half + 2 * S - 2) / S);
  const double m = 2 * S * R + S;
  const double aperture = (m * n * S + m * m * S + (2 * R + 1) * (2 * R + 1) * S * S) * kSecPerKernelStep;
  return psf + gauss + aperture;
}

}  // namespace

Expected<RenderCost> estimateRenderCost(const PinholeCamera& cam, const MarkerLook& look, const OpticalFrame& frame,
                                        const RenderSettings& settings) {
  BM_ASSIGN_OR_RETURN(const RenderPlan plan, planRender(cam, look, frame, settings));
  const int S = settings.samplesPerPx, E = settings.edgeSubsamples;
  RenderCost c;
  c.kernelRadiusPx = plan.Rb;
  if (plan.gradient)
    c.kernels = 1 + static_cast<int64_t>(std::ceil((plan.rMax - plan.rMin) / settings.defocusBinPx));
  const double k0 = kernelSeconds(plan.rMin, frame.psf, S), k1 = kernelSeconds(plan.rMax, frame.psf, S);
  c.kernelSeconds = plan.gradient ? 0.5 * (k0 + k1) * static_cast<double>(c.kernels) : k1;
  if (plan.x0 > plan.x1 || plan.y0 > plan.y1) {
    c.seconds = c.kernelSeconds;
    return c;
  }
  const double w = plan.x1 - plan.x0 + 1, h = plan.y1 - plan.y0 + 1;
  c.sourcePixels = static_cast<int64_t>(w * h);
  // The colour boundaries' length in marker units (the body's square, the
  // disk, the dots, the quiet zone's border when the background differs), in
  // pixels at the marker's largest scale; a pixel within about two pixels of one
  // is split into cells (the renderer's conservative distance test).
  double boundary = 4.0 + 2.0 * std::numbers::pi * marker::kDiskRadius;
  const auto slots = marker::slotsForId(look.id);
  for (int k = 0; k < marker::kSlotCount; ++k)
    if (slots[static_cast<size_t>(k)]) boundary += 2.0 * std::numbers::pi * marker::kDotRadius;
  if (look.backgroundAlbedo != look.paperAlbedo) boundary += 8.0 * marker::kQuietHalfSide;
  const double pxPerUnit = plan.longestSidePx / (2.0 * marker::kQuietHalfSide);
  const double edge = std::min(w * h, boundary * pxPerUnit * 4.0 + 64.0);
  c.edgePixels = static_cast<int64_t>(edge);
  const double taps = (2.0 * plan.Rb + 1) * (2.0 * plan.Rb + 1);
  const double lattice = (w + 3) * (h + 3) * kSecPerLatticePoint;
  const double uniform = (w * h - edge) * taps * kSecPerUniformTap;
  // Of an edge pixel's S x S cells, about S lie near the boundary and get E x E samples.
  const double cells = edge * (double(S) * S * kSecPerCell + double(S) * E * E * kSecPerSubsample);
  const double scatter = edge * taps * double(S) * S * kSecPerFineTap;
  c.samplingSeconds = lattice + cells;
  c.scatterSeconds = uniform + scatter;
  c.seconds = c.kernelSeconds + c.samplingSeconds + c.scatterSeconds;
  return c;
}

}  // namespace blurmatch::hwsim

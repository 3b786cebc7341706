#include "estimation/diagnose/analysis.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <numeric>
#include <thread>

#include <Eigen/Dense>
#include <ceres/rotation.h>

#include "config/parallel.h"

namespace blurmatch::estimation::diagnose {
namespace {

using model::ForwardModel;
using model::PixelKind;

constexpr int kDiskSectors = 16;
constexpr int kSideStretches = 8;

struct PixelGeometry {
  double s = 0, phi = 0, depth = 0, mx = 0, my = 0;
  bool ok = false;
};

// The pixel's signed distance to its edge and the normal's angle, from the
// frame's pose and the intrinsics (for plots and scores; the fit uses the model's own).
// A frame's plane map (once a frame; each pixel is then a few multiplications).
struct PlaneMap {
  bool ok = false;
  double H[9];
};
PlaneMap planeMapOf(const model::ModelCamera& cam, const double* pose) {
  PlaneMap m;
  double R[9];
  ceres::AngleAxisToRotationMatrix(pose, ceres::RowMajorAdapter3x3(R));
  m.ok = ForwardModel::planeMap(cam, R, pose + 3, m.H);
  return m;
}

PixelGeometry geometryOf(const model::ModelCamera& cam, const PlaneMap& map, const model::ModelPixel& px) {
  PixelGeometry g;
  if (!map.ok) return g;
  ForwardModel::PixelRay<double> ray;
  double x, y, D[4];
  ForwardModel::undistortPixel(cam, cam.distortion.data(), cam.distorted(), px.u, px.v, x, y, D);
  if (!ForwardModel::rayThrough(map.H, x, y, D, ray)) return g;
  g.mx = ray.mx, g.my = ray.my, g.depth = ray.depth, g.ok = true;
  if (px.kind == PixelKind::kInk || px.kind == PixelKind::kPaper) return g;
  double kappa;
  ForwardModel::edgeDistance(ray, px.kind, g.s, g.phi, kappa);
  return g;
}

// The frame's PSF (r, l, theta) at the marker centre, as the fitted model gives it
// (every effect with a `psf` hook, whatever their names).
void framePsf(const ForwardModel& model, const model::ModelCamera& cam, const FitFrame& frame,
              const ModelParams& params, size_t f, double& r, double& l, double& theta) {
  const double* session[32];
  for (int b = 0; b < model.sessionBlockCount(); ++b) session[b] = params.session[b].data();
  const auto psf = model.centrePsf(model.prepare(cam, frame.context, params.frames[f].data(), session));
  r = psf.rPx, l = psf.lPx, theta = psf.thetaRad;
}

double zScore(double projection, double norm2) { return norm2 > 0 ? projection / std::sqrt(norm2) : 0.0; }

}  // namespace

ResidualAnalysis analyseResiduals(const ForwardModel& model, const model::ModelCamera& cam,
                                  const std::vector<FitFrame>& frames, const SessionFit& fit, int threads) {
  ResidualAnalysis out;
  double asymP = 0, asymN = 0, tailSum = 0, hP = 0, hN = 0;
  int64_t tailN = 0;
  std::vector<double> curvatureT, levelT;
  struct Group {
    EdgeProfileResidual p;
    double sumZ2 = 0, widthP = 0, shiftP = 0, depth = 0;
    int n = 0;
  };
  std::vector<Group> all;
  std::vector<std::pair<double, double>> widthDepth;  // (depth - centre, width proxy), weights via n
  std::vector<double> widthW;
  // Each frame on its own (on `threads` threads), then merged in frame order.
  struct Part {
    double asymP = 0, asymN = 0, tailSum = 0, hP = 0, hN = 0;
    int64_t tailN = 0;
    std::vector<double> curvatureT, levelT;
    std::vector<Group> all;
    std::vector<std::pair<double, double>> widthDepth;
    std::vector<double> widthW;
    double chi2PerPixel = 0;
    ResidualImage img;
  };
  // Frames go through in batches, and after each only the worst profiles and
  // residual images are kept (kKeptProfiles, kKeptResidualImages): the memory
  // follows the batch, not the session's length. The worst of the whole session
  // are always among the worst kept so far, so the result is the same as
  // keeping everything and taking its head (ties broken by frame and place).
  constexpr size_t kBatch = 64;
  std::vector<Part> parts(std::min(kBatch, frames.size()));
  size_t batchStart = 0;
  auto analyseFrame = [&](size_t k) {  // the totals' names, bound to the frame's part
    const size_t f = batchStart + k;
    Part& part = parts[k];
    part = Part{};
    double &asymP = part.asymP, &asymN = part.asymN, &tailSum = part.tailSum, &hP = part.hP, &hN = part.hN;
    int64_t& tailN = part.tailN;
    auto &curvatureT = part.curvatureT, &levelT = part.levelT, &widthW = part.widthW;
    auto& all = part.all;
    auto& widthDepth = part.widthDepth;
    const auto& frame = frames[f];
    const auto& block = fit.params.frames[f];
    double r, l, theta;
    framePsf(model, cam, frame, fit.params, f, r, l, theta);
    const PlaneMap map = planeMapOf(cam, block.data());
    std::map<std::pair<int, int>, Group> groups;
    std::map<int, std::pair<double, int>> levelBins;
    int u0 = 1 << 30, v0 = 1 << 30, u1 = -1, v1 = -1;
    double chi2 = 0;
    for (const auto& px : frame.pixels) u0 = std::min(u0, px.u), v0 = std::min(v0, px.v), u1 = std::max(u1, px.u),
                                         v1 = std::max(v1, px.v);
    ResidualImage img;
    img.frame = f, img.frameIndex = frame.index;
    if (u1 >= 0) {
      img.u0 = u0, img.v0 = v0, img.width = u1 - u0 + 1, img.height = v1 - v0 + 1;
      img.z.assign(static_cast<size_t>(img.width) * img.height, std::nanf(""));
    }
    for (size_t i = 0; i < frame.pixels.size(); ++i) {
      const auto& px = frame.pixels[i];
      const double res = fit.residualsDn[f][i];
      const double z = res / px.sigma;
      chi2 += z * z;
      img.z[static_cast<size_t>(px.v - v0) * img.width + (px.u - u0)] = static_cast<float>(z);
      const PixelGeometry g = geometryOf(cam, map, px);
      if (!g.ok) continue;
      if (px.kind == PixelKind::kInk || px.kind == PixelKind::kPaper) {
        const int bin = static_cast<int>(std::floor((std::atan2(g.my, g.mx) + M_PI) / (2 * M_PI) * 8)) % 8 +
                        (px.kind == PixelKind::kInk ? 0 : 8);
        levelBins[bin].first += z, levelBins[bin].second += 1;
        continue;
      }
      const double support = r + l * std::abs(std::cos(g.phi - theta)) +
                             0.5 * (std::abs(std::cos(g.phi)) + std::abs(std::sin(g.phi)));
      const double sc = std::max(support, 0.5);
      const double u = g.s / sc;
      if (std::abs(u) < 1) {
        const double bump = 1 - std::abs(u);
        asymP += z * bump, asymN += bump * bump;
        const double hs = std::cos(g.phi) * (u > 0 ? 1 : -1);
        hP += z * hs, hN += hs * hs;
      } else if (std::abs(g.s) < support + 2.5) {
        tailSum += z * z, ++tailN;
      }
      int key, sector;
      if (px.kind == PixelKind::kDisk) {
        key = 4;
        sector = static_cast<int>(std::floor((std::atan2(g.my, g.mx) + M_PI) / (2 * M_PI) * kDiskSectors)) %
                 kDiskSectors;
      } else {
        key = static_cast<int>(px.kind);
        const double along = (key == 0 || key == 2) ? g.mx : g.my;
        sector = std::clamp(static_cast<int>(std::floor((along + 0.5) * kSideStretches)), 0, kSideStretches - 1);
      }
      Group& gr = groups[{key, sector}];
      gr.p.frame = f, gr.p.frameIndex = frame.index;
      gr.p.edge = key == 4 ? "disk" : "side" + std::to_string(key);
      gr.p.sector = sector;
      gr.sumZ2 += z * z;
      ++gr.n;
      gr.p.normalRad += g.phi;  // averaged below (sectors are narrow)
      gr.depth += g.depth - block[5];
      if (std::abs(u) < 1) {
        gr.widthP += -z * (u > 0 ? 1 : -1);
        gr.shiftP += z;
      }
      gr.p.points.push_back({g.s, px.value, fit.predictedDn[f][i]});
    }
    part.chi2PerPixel = chi2 / std::max<size_t>(1, frame.pixels.size());
    part.img = std::move(img);
    // Side curvature: a parabola through the stretches' edge shifts, per side.
    for (int side = 0; side < 4; ++side) {
      std::vector<double> xs, ys, ws;
      for (int k = 0; k < kSideStretches; ++k) {
        const auto it = groups.find({side, k});
        if (it == groups.end() || it->second.n < 5) continue;
        xs.push_back((k + 0.5) / kSideStretches * 2 - 1);
        ys.push_back(it->second.shiftP / it->second.n);
        ws.push_back(it->second.n);
      }
      if (xs.size() < 5) continue;
      Eigen::MatrixXd a(xs.size(), 3);
      Eigen::VectorXd b(xs.size());
      for (size_t k = 0; k < xs.size(); ++k) {
        const double w = std::sqrt(ws[k]);
        a(k, 0) = w, a(k, 1) = w * xs[k], a(k, 2) = w * xs[k] * xs[k], b(k) = w * ys[k];
      }
      const Eigen::MatrixXd ata = a.transpose() * a;
      const Eigen::VectorXd c = ata.ldlt().solve(a.transpose() * b);
      const double var = ata.inverse()(2, 2);
      curvatureT.push_back(c(2) / std::sqrt(std::max(var, 1e-12)));
    }
    for (const auto& [bin, sn] : levelBins)
      if (sn.second >= 10) levelT.push_back(sn.first / std::sqrt(sn.second));
    for (auto& [key, gr] : groups) {
      if (gr.n == 0) continue;
      gr.p.chi2PerPixel = gr.sumZ2 / gr.n;
      gr.p.normalRad /= gr.n;
      gr.p.widthChangePx = gr.widthP / gr.n;
      gr.p.shiftPx = gr.shiftP / gr.n;
      gr.depth /= gr.n;
      std::sort(gr.p.points.begin(), gr.p.points.end(),
                [](const ProfilePoint& x, const ProfilePoint& y) { return x.sPx < y.sPx; });
      widthDepth.push_back({gr.depth, gr.widthP / gr.n});
      widthW.push_back(gr.n);
      all.push_back(std::move(gr));
    }
    };
  // Worst first: chi2 per pixel, then the earlier frame, then the place on the marker.
  auto worseGroup = [](const Group& a, const Group& b) {
    if (a.p.chi2PerPixel != b.p.chi2PerPixel) return a.p.chi2PerPixel > b.p.chi2PerPixel;
    if (a.p.frame != b.p.frame) return a.p.frame < b.p.frame;
    if (a.p.edge != b.p.edge) return a.p.edge < b.p.edge;
    return a.p.sector < b.p.sector;
  };
  std::vector<std::pair<double, ResidualImage>> kept;  // (chi2 per pixel, image)
  auto worseImage = [](const std::pair<double, ResidualImage>& a, const std::pair<double, ResidualImage>& b) {
    if (a.first != b.first) return a.first > b.first;
    return a.second.frame < b.second.frame;
  };
  for (batchStart = 0; batchStart < frames.size(); batchStart += kBatch) {
    const size_t n = std::min(kBatch, frames.size() - batchStart);
    parallelFor(n, threads, analyseFrame);
    for (size_t k = 0; k < n; ++k) {
      Part& part = parts[k];
      asymP += part.asymP, asymN += part.asymN, tailSum += part.tailSum, hP += part.hP, hN += part.hN;
      tailN += part.tailN;
      curvatureT.insert(curvatureT.end(), part.curvatureT.begin(), part.curvatureT.end());
      levelT.insert(levelT.end(), part.levelT.begin(), part.levelT.end());
      widthDepth.insert(widthDepth.end(), part.widthDepth.begin(), part.widthDepth.end());
      widthW.insert(widthW.end(), part.widthW.begin(), part.widthW.end());
      for (auto& g : part.all) all.push_back(std::move(g));
      kept.emplace_back(part.chi2PerPixel, std::move(part.img));
      part = Part{};
    }
    if (all.size() > kKeptProfiles) {
      std::nth_element(all.begin(), all.begin() + kKeptProfiles, all.end(), worseGroup);
      all.resize(kKeptProfiles);
    }
    if (kept.size() > kKeptResidualImages) {
      std::nth_element(kept.begin(), kept.begin() + kKeptResidualImages, kept.end(), worseImage);
      kept.resize(kKeptResidualImages);
    }
  }
  // Width against depth: the slope's z-score (weighted least squares).
  if (widthDepth.size() >= 3) {
    double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (size_t k = 0; k < widthDepth.size(); ++k) {
      const double w = widthW[k];
      const double x = widthDepth[k].first, y = widthDepth[k].second;
      sw += w, sx += w * x, sy += w * y, sxx += w * x * x, sxy += w * x * y;
    }
    const double det = sw * sxx - sx * sx;
    if (det > 0) {
      const double slope = (sw * sxy - sx * sy) / det;
      // Each group's proxy has variance ~1 / n (z units): slope variance sw / det.
      out.scores.widthVsPosition = std::abs(slope) / std::sqrt(sw / det);
    }
  }
  auto rmsOf = [](const std::vector<double>& t) {
    if (t.empty()) return 0.0;
    double s = 0;
    for (double x : t) s += x * x;
    return std::sqrt(s / t.size());
  };
  out.scores.profileAsymmetry = std::abs(zScore(asymP, asymN));
  out.scores.tailExcess = tailN > 0 ? (tailSum - tailN) / std::sqrt(2.0 * tailN) : 0;
  out.scores.sideCurvature = rmsOf(curvatureT);
  out.scores.levelVariation = rmsOf(levelT);
  out.scores.horizontalAsymmetry = std::abs(zScore(hP, hN));
  std::sort(all.begin(), all.end(), worseGroup);
  for (auto& g : all) out.profiles.push_back(std::move(g.p));
  std::sort(kept.begin(), kept.end(), worseImage);
  for (auto& [c, img] : kept) out.images.push_back(std::move(img));
  return out;
}

}  // namespace blurmatch::estimation::diagnose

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
// Frames are analysed in batches of this many; after each batch only the worst
// profiles and residual images are kept.
constexpr size_t kBatch = 64;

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
struct CentrePsf {
  double r = 0, l = 0, theta = 0;
};
CentrePsf framePsf(const ForwardModel& model, const model::ModelCamera& cam, const FitFrame& frame,
                   const ModelParams& params, size_t f) {
  const double* session[32];
  for (int b = 0; b < model.sessionBlockCount(); ++b) session[b] = params.session[b].data();
  const auto psf = model.centrePsf(model.prepare(cam, frame.context, params.frames[f].data(), session));
  return {psf.rPx, psf.lPx, psf.thetaRad};
}

double zScore(double projection, double norm2) { return norm2 > 0 ? projection / std::sqrt(norm2) : 0.0; }

double rmsOf(const std::vector<double>& t) {
  if (t.empty()) return 0.0;
  double s = 0;
  for (double x : t) s += x * x;
  return std::sqrt(s / t.size());
}

// The pixels of one edge profile (one stretch of one edge of one frame), summed.
struct Group {
  EdgeProfileResidual p;
  double sumZ2 = 0, widthP = 0, shiftP = 0, depth = 0;
  int n = 0;
};
using GroupKey = std::pair<int, int>;  // (edge: side 0..3 or 4 for the disk, sector or stretch)

// The sums the structure scores are made of, over any set of frames.
struct ScoreSums {
  double asymP = 0, asymN = 0;  // profile asymmetry: projection on the odd bump, its norm
  double tailSum = 0;           // sum of z^2 just outside the PSF's support
  int64_t tailN = 0;            // and its pixels
  double hP = 0, hN = 0;        // horizontal asymmetry: projection, norm
  std::vector<double> curvatureT, levelT;  // a t-value per side of a frame, per level bin of a frame
  std::vector<std::pair<double, double>> widthDepth;  // per profile (depth - centre, width proxy)
  std::vector<double> widthW;                         // and its pixels (the weight)

  void add(const ScoreSums& o) {
    asymP += o.asymP, asymN += o.asymN, tailSum += o.tailSum, hP += o.hP, hN += o.hN;
    tailN += o.tailN;
    curvatureT.insert(curvatureT.end(), o.curvatureT.begin(), o.curvatureT.end());
    levelT.insert(levelT.end(), o.levelT.begin(), o.levelT.end());
    widthDepth.insert(widthDepth.end(), o.widthDepth.begin(), o.widthDepth.end());
    widthW.insert(widthW.end(), o.widthW.begin(), o.widthW.end());
  }
};

// One frame's share of the analysis.
struct FrameAnalysis {
  ScoreSums sums;
  std::vector<Group> groups;  // its edge profiles, in (edge, sector) order
  double chi2PerPixel = 0;
  ResidualImage img;
};

// An image of NaN over the bounding box of the frame's fitted pixels.
ResidualImage emptyResidualImage(const FitFrame& frame, size_t f) {
  int u0 = 1 << 30, v0 = 1 << 30, u1 = -1, v1 = -1;
  for (const auto& px : frame.pixels)
    u0 = std::min(u0, px.u), v0 = std::min(v0, px.v), u1 = std::max(u1, px.u), v1 = std::max(v1, px.v);
  ResidualImage img;
  img.frame = f, img.frameIndex = frame.index;
  if (u1 >= 0) {
    img.u0 = u0, img.v0 = v0, img.width = u1 - u0 + 1, img.height = v1 - v0 + 1;
    img.z.assign(static_cast<size_t>(img.width) * img.height, std::nanf(""));
  }
  return img;
}

// A plateau pixel's z into its level bin: 8 directions around the marker, ink and paper apart.
void addPlateauPixel(const model::ModelPixel& px, const PixelGeometry& g, double z,
                     std::map<int, std::pair<double, int>>& levelBins) {
  const int bin = static_cast<int>(std::floor((std::atan2(g.my, g.mx) + M_PI) / (2 * M_PI) * 8)) % 8 +
                  (px.kind == PixelKind::kInk ? 0 : 8);
  levelBins[bin].first += z, levelBins[bin].second += 1;
}

// Where an edge pixel lies against the local PSF: `support` its half-width
// along the normal, `u` the distance in units of it (|u| < 1: inside).
struct EdgePlace {
  double support = 0, u = 0;
};
EdgePlace edgePlaceOf(const PixelGeometry& g, const CentrePsf& psf) {
  EdgePlace e;
  e.support = psf.r + psf.l * std::abs(std::cos(g.phi - psf.theta)) +
              0.5 * (std::abs(std::cos(g.phi)) + std::abs(std::sin(g.phi)));
  const double sc = std::max(e.support, 0.5);
  e.u = g.s / sc;
  return e;
}

// The asymmetry and tail sums of one edge pixel.
void scoreEdgePixel(const PixelGeometry& g, const EdgePlace& e, double z, ScoreSums& sums) {
  if (std::abs(e.u) < 1) {
    const double bump = 1 - std::abs(e.u);
    sums.asymP += z * bump, sums.asymN += bump * bump;
    const double hs = std::cos(g.phi) * (e.u > 0 ? 1 : -1);
    sums.hP += z * hs, sums.hN += hs * hs;
  } else if (std::abs(g.s) < e.support + 2.5) {
    sums.tailSum += z * z, ++sums.tailN;
  }
}

// The profile an edge pixel belongs to: a sector of the disk, a stretch of a side.
GroupKey groupKeyOf(const model::ModelPixel& px, const PixelGeometry& g) {
  if (px.kind == PixelKind::kDisk) {
    const int sector =
        static_cast<int>(std::floor((std::atan2(g.my, g.mx) + M_PI) / (2 * M_PI) * kDiskSectors)) % kDiskSectors;
    return {4, sector};
  }
  const int key = static_cast<int>(px.kind);
  const double along = (key == 0 || key == 2) ? g.mx : g.my;
  return {key, std::clamp(static_cast<int>(std::floor((along + 0.5) * kSideStretches)), 0, kSideStretches - 1)};
}

// One edge pixel into its profile's sums (`centreDepthM`: the frame's marker depth).
void addToGroup(Group& gr, const GroupKey& key, size_t f, const FitFrame& frame, const model::ModelPixel& px,
                const PixelGeometry& g, const EdgePlace& e, double z, double centreDepthM, double predictedDn) {
  gr.p.frame = f, gr.p.frameIndex = frame.index;
  gr.p.edge = key.first == 4 ? "disk" : "side" + std::to_string(key.first);
  gr.p.sector = key.second;
  gr.sumZ2 += z * z;
  ++gr.n;
  gr.p.normalRad += g.phi;  // averaged in closeGroups (sectors are narrow)
  gr.depth += g.depth - centreDepthM;
  if (std::abs(e.u) < 1) {
    gr.widthP += -z * (e.u > 0 ? 1 : -1);
    gr.shiftP += z;
  }
  gr.p.points.push_back({g.s, px.value, predictedDn});
}

// Side curvature: a weighted parabola through the stretches' edge shifts, per
// side with at least 5 stretches of at least 5 pixels; its t-value each.
void addSideCurvatures(const std::map<GroupKey, Group>& groups, std::vector<double>& curvatureT) {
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
}

// Level variation: a t-value per level bin of at least 10 pixels.
void addLevelVariations(const std::map<int, std::pair<double, int>>& levelBins, std::vector<double>& levelT) {
  for (const auto& [bin, sn] : levelBins)
    if (sn.second >= 10) levelT.push_back(sn.first / std::sqrt(sn.second));
}

// The profiles' sums to means (and their points in order of s), into `out`.
void closeGroups(std::map<GroupKey, Group>& groups, FrameAnalysis& out) {
  for (auto& [key, gr] : groups) {
    if (gr.n == 0) continue;
    gr.p.chi2PerPixel = gr.sumZ2 / gr.n;
    gr.p.normalRad /= gr.n;
    gr.p.widthChangePx = gr.widthP / gr.n;
    gr.p.shiftPx = gr.shiftP / gr.n;
    gr.depth /= gr.n;
    std::sort(gr.p.points.begin(), gr.p.points.end(),
              [](const ProfilePoint& x, const ProfilePoint& y) { return x.sPx < y.sPx; });
    out.sums.widthDepth.push_back({gr.depth, gr.widthP / gr.n});
    out.sums.widthW.push_back(gr.n);
    out.groups.push_back(std::move(gr));
  }
}

// Frame f of the fit: its residual image, its profiles and its share of the scores' sums.
FrameAnalysis analyseFrame(const ForwardModel& model, const model::ModelCamera& cam,
                           const std::vector<FitFrame>& frames, const SessionFit& fit, size_t f) {
  FrameAnalysis out;
  const auto& frame = frames[f];
  const auto& block = fit.params.frames[f];
  const CentrePsf psf = framePsf(model, cam, frame, fit.params, f);
  const PlaneMap map = planeMapOf(cam, block.data());
  std::map<GroupKey, Group> groups;
  std::map<int, std::pair<double, int>> levelBins;
  ResidualImage img = emptyResidualImage(frame, f);
  double chi2 = 0;
  for (size_t i = 0; i < frame.pixels.size(); ++i) {
    const auto& px = frame.pixels[i];
    const double z = fit.residualsDn[f][i] / px.sigma;
    chi2 += z * z;
    img.z[static_cast<size_t>(px.v - img.v0) * img.width + (px.u - img.u0)] = static_cast<float>(z);
    const PixelGeometry g = geometryOf(cam, map, px);
    if (!g.ok) continue;
    if (px.kind == PixelKind::kInk || px.kind == PixelKind::kPaper) {
      addPlateauPixel(px, g, z, levelBins);
      continue;
    }
    const EdgePlace e = edgePlaceOf(g, psf);
    scoreEdgePixel(g, e, z, out.sums);
    const GroupKey key = groupKeyOf(px, g);
    addToGroup(groups[key], key, f, frame, px, g, e, z, block[5], fit.predictedDn[f][i]);
  }
  out.chi2PerPixel = chi2 / std::max<size_t>(1, frame.pixels.size());
  out.img = std::move(img);
  addSideCurvatures(groups, out.sums.curvatureT);
  addLevelVariations(levelBins, out.sums.levelT);
  closeGroups(groups, out);
  return out;
}

// Worst first: chi2 per pixel, then the earlier frame, then the place on the marker.
bool worseGroup(const Group& a, const Group& b) {
  if (a.p.chi2PerPixel != b.p.chi2PerPixel) return a.p.chi2PerPixel > b.p.chi2PerPixel;
  if (a.p.frame != b.p.frame) return a.p.frame < b.p.frame;
  if (a.p.edge != b.p.edge) return a.p.edge < b.p.edge;
  return a.p.sector < b.p.sector;
}

using ScoredImage = std::pair<double, ResidualImage>;  // (chi2 per pixel, image)
bool worseImage(const ScoredImage& a, const ScoredImage& b) {
  if (a.first != b.first) return a.first > b.first;
  return a.second.frame < b.second.frame;
}

// The worst `keep` of `v` (in no order), the rest dropped.
template <typename T, typename Worse>
void keepWorst(std::vector<T>& v, size_t keep, Worse worse) {
  if (v.size() <= keep) return;
  std::nth_element(v.begin(), v.begin() + keep, v.end(), worse);
  v.resize(keep);
}

// Width against depth: the slope's z-score (weighted least squares); 0 with
// fewer than 3 profiles or no spread in depth.
double widthVsPositionScore(const ScoreSums& s) {
  if (s.widthDepth.size() < 3) return 0;
  double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t k = 0; k < s.widthDepth.size(); ++k) {
    const double w = s.widthW[k];
    const double x = s.widthDepth[k].first, y = s.widthDepth[k].second;
    sw += w, sx += w * x, sy += w * y, sxx += w * x * x, sxy += w * x * y;
  }
  const double det = sw * sxx - sx * sx;
  if (!(det > 0)) return 0;
  const double slope = (sw * sxy - sx * sy) / det;
  // Each group's proxy has variance ~1 / n (z units): slope variance sw / det.
  return std::abs(slope) / std::sqrt(sw / det);
}

StructureScores scoresOf(const ScoreSums& s) {
  StructureScores out;
  out.widthVsPosition = widthVsPositionScore(s);
  out.profileAsymmetry = std::abs(zScore(s.asymP, s.asymN));
  out.tailExcess = s.tailN > 0 ? (s.tailSum - s.tailN) / std::sqrt(2.0 * s.tailN) : 0;
  out.sideCurvature = rmsOf(s.curvatureT);
  out.levelVariation = rmsOf(s.levelT);
  out.horizontalAsymmetry = std::abs(zScore(s.hP, s.hN));
  return out;
}

}  // namespace

ResidualAnalysis analyseResiduals(const ForwardModel& model, const model::ModelCamera& cam,
                                  const std::vector<FitFrame>& frames, const SessionFit& fit, int threads) {
  // Each frame on its own (on `threads` threads), then merged in frame order.
  // Frames go through in batches, and after each only the worst profiles and
  // residual images are kept (kKeptProfiles, kKeptResidualImages): the memory
  // follows the batch, not the session's length. The worst of the whole session
  // are always among the worst kept so far, so the result is the same as
  // keeping everything and taking its head (ties broken by frame and place).
  ScoreSums sums;
  std::vector<Group> profiles;
  std::vector<ScoredImage> images;
  std::vector<FrameAnalysis> parts(std::min(kBatch, frames.size()));
  for (size_t batchStart = 0; batchStart < frames.size(); batchStart += kBatch) {
    const size_t n = std::min(kBatch, frames.size() - batchStart);
    parallelFor(n, threads, [&](size_t k) { parts[k] = analyseFrame(model, cam, frames, fit, batchStart + k); });
    for (size_t k = 0; k < n; ++k) {
      FrameAnalysis& part = parts[k];
      sums.add(part.sums);
      for (auto& g : part.groups) profiles.push_back(std::move(g));
      images.emplace_back(part.chi2PerPixel, std::move(part.img));
      part = FrameAnalysis{};
    }
    keepWorst(profiles, kKeptProfiles, worseGroup);
    keepWorst(images, kKeptResidualImages, worseImage);
  }
  ResidualAnalysis out;
  out.scores = scoresOf(sums);
  std::sort(profiles.begin(), profiles.end(), worseGroup);
  for (auto& g : profiles) out.profiles.push_back(std::move(g.p));
  std::sort(images.begin(), images.end(), worseImage);
  for (auto& [c, img] : images) out.images.push_back(std::move(img));
  return out;
}

}  // namespace blurmatch::estimation::diagnose

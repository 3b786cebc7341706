#include "estimation/corners.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "config/log.h"
#include "estimation/edge_model.h"
#include "estimation/esf_table.h"
#include "estimation/lane_sums.h"
#include "estimation/lens.h"
#include "estimation/marker_geometry.h"
#include "estimation/planar_pose.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

constexpr int kChunksPerSide = 8;

// One stretch of a side's band: its pixels' offsets from the side's middle
// (px), their values and, through a lens, their scales (lens.h; else empty).
struct Stretch {
  std::vector<double> dx, dy, value, scale;
  double sMin = 1e300, sMax = -1e300;  // the pixels' signed distances' range
};

// One side's fit: the line (psi, the normal's angle towards the bright side;
// rho, its offset from the side's middle `mid` along that normal, px; for the
// paper family also d, the disk ESF's radius) shared by the stretches of the
// side, and each stretch's own dark and bright levels. The pixel's signed
// distance is s = n(psi) . (x - mid) - rho. The exact family holds the PSF (its ESF
// tabulated); the paper family fits d. Levenberg-Marquardt written out with the
// levels eliminated (the normal equations' Schur complement on the line):
// m + 2K unknowns in a block-arrow pattern, for which Ceres' general machinery
// cost more than the model itself.
struct SideProblem {
  std::vector<const Stretch*> chunks;  // their offsets from mid
  const EsfTable* esf = nullptr;  // exact family; null: paper family
  int m() const { return esf ? 2 : 3; }

  // E and its derivatives by s and (paper) d at one pixel.
  void spread(double sPx, double d, double& e, double& dS, double& dD) const {
    dD = 0;
    if (esf) {
      esf->eval(sPx, e, dS);
      return;
    }
    const double t = sPx / d;
    if (t <= -1.0 || t >= 1.0) {
      e = t >= 1.0 ? 1.0 : 0.0;
      dS = 0;
      return;
    }
    e = paperEdgeSpread(sPx, d);
    const double g = 2.0 * std::sqrt(1.0 - t * t) / std::numbers::pi;  // dg/dt
    dS = g / d;
    dD = -g * t / d;
  }

  // Half the sum of squared residuals; with `normal`, the pieces of the normal
  // equations: the line block, the line-levels and levels blocks per stretch,
  // and the gradients.
  struct Normal {
    Eigen::Matrix3d ll = Eigen::Matrix3d::Zero();
    Eigen::Vector3d gl = Eigen::Vector3d::Zero();
    std::vector<Eigen::Matrix<double, 3, 2>> le;
    std::vector<Eigen::Matrix2d> ee;
    std::vector<Eigen::Vector2d> ge;
  };
  double evaluate(const double* line, const std::vector<std::array<double, 2>>& levels, Normal* normal) const {
    return esf ? evaluateFamily<false>(line, levels, normal) : evaluateFamily<true>(line, levels, normal);
  }
  // evaluate's work (upper triangles); with kPaper the Jacobian's third
  // column (d) is there, else it is 0 and left out. Two passes over each
  // stretch: the ESF at every pixel (a table lookup or the paper's closed
  // form), then the sums in partial sums (lane_sums.h; C took a sixth
  // less time than with one running sum per term).
  // The sums' terms: the cost, the line block (upper triangle) and its
  // gradient, and each stretch's line-levels block, levels block and gradient.
  enum Term { kCost, kLl00, kLl01, kLl02, kLl11, kLl12, kLl22, kGl0, kGl1, kGl2,
              kLe00, kLe01, kLe10, kLe11, kLe20, kLe21, kEe00, kEe01, kEe11, kGe0, kGe1, kTerms };
  template <bool kPaper>
  double evaluateFamily(const double* line, const std::vector<std::array<double, 2>>& levels, Normal* normal) const {
    const double nx = std::cos(line[0]), ny = std::sin(line[0]);
    if (normal) {
      *normal = Normal{};
      normal->le.resize(chunks.size());
      normal->ee.resize(chunks.size());
      normal->ge.resize(chunks.size());
    }
    // The line's terms over every stretch (kCost..kGl2); the stretch's own from kLe00 on.
    alignas(64) double acc[kTerms][kSumLanes] = {};
    for (size_t k = 0; k < chunks.size(); ++k) {
      const Stretch& ch = *chunks[k];
      const double lo = levels[k][0], contrast = levels[k][1] - levels[k][0];
      const bool lens = !ch.scale.empty();
      const size_t n = ch.value.size();
      scratch_.resize(3 * n);
      const double* const dxs = ch.dx.data();
      const double* const dys = ch.dy.data();
      double* const es = scratch_.data();
      double* const dSws = es + n;  // contrast dE/ds w
      double* const dDs = dSws + n;  // contrast dE/dd (paper)
      for (int t = kLe00; t < kTerms; ++t)
        for (int j = 0; j < kSumLanes; ++j) acc[t][j] = 0.0;
      // Through a lens the line is in undistorted coordinates and the
      // distance is scaled into sensor pixels (lens.h).
      const double* const ws = lens ? ch.scale.data() : nullptr;
      auto spreadAt = [&](size_t i, double w) {
        const double sPx = w * (nx * dxs[i] + ny * dys[i] - line[1]);
        double e, dS, dD = 0;
        if constexpr (kPaper) spread(sPx, line[2], e, dS, dD);
        else esf->eval(sPx, e, dS);
        es[i] = e, dSws[i] = contrast * dS * w, dDs[i] = contrast * dD;
      };
      if (ws)
        for (size_t i = 0; i < n; ++i) spreadAt(i, ws[i]);
      else
        for (size_t i = 0; i < n; ++i) spreadAt(i, 1.0);
      auto add = [&](size_t i, int j) __attribute__((always_inline)) {
        const double e = es[i];
        const double r = lo + contrast * e - ch.value[i];
        acc[kCost][j] += 0.5 * r * r;
        const double dSw = dSws[i];
        const double j0 = dSw * (-ny * dxs[i] + nx * dys[i]), j1 = -dSw;
        const double e0 = 1.0 - e, e1 = e;
        acc[kLl00][j] += j0 * j0, acc[kLl01][j] += j0 * j1, acc[kLl11][j] += j1 * j1;
        acc[kGl0][j] += j0 * r, acc[kGl1][j] += j1 * r;
        acc[kLe00][j] += j0 * e0, acc[kLe01][j] += j0 * e1, acc[kLe10][j] += j1 * e0, acc[kLe11][j] += j1 * e1;
        acc[kEe00][j] += e0 * e0, acc[kEe01][j] += e0 * e1, acc[kEe11][j] += e1 * e1;
        acc[kGe0][j] += e0 * r, acc[kGe1][j] += e1 * r;
        if constexpr (kPaper) {
          const double j2 = dDs[i];
          acc[kLl02][j] += j0 * j2, acc[kLl12][j] += j1 * j2, acc[kLl22][j] += j2 * j2;
          acc[kGl2][j] += j2 * r;
          acc[kLe20][j] += j2 * e0, acc[kLe21][j] += j2 * e1;
        }
      };
      forEachInLanes(n, add);
      if (!normal) continue;
      double sum[kTerms];
      addUpLanes(acc, sum, kLe00, kTerms);
      normal->le[k] << sum[kLe00], sum[kLe01], sum[kLe10], sum[kLe11], sum[kLe20], sum[kLe21];
      normal->ee[k] << sum[kEe00], sum[kEe01], sum[kEe01], sum[kEe11];
      normal->ge[k] << sum[kGe0], sum[kGe1];
    }
    double sum[kTerms];
    addUpLanes(acc, sum, kCost, kGl2 + 1);
    if (normal) {
      normal->ll << sum[kLl00], sum[kLl01], sum[kLl02], sum[kLl01], sum[kLl11], sum[kLl12], sum[kLl02], sum[kLl12],
          sum[kLl22];
      normal->gl << sum[kGl0], sum[kGl1], sum[kGl2];
    }
    return sum[kCost];
  }
  mutable std::vector<double> scratch_;  // evaluateFamily's per-pixel values

  // The line block of the Schur complement of the (damped) normal equations,
  // and the reduced gradient.
  void reduce(const Normal& n, double lambda, Eigen::MatrixXd& schur, Eigen::VectorXd& g,
              std::vector<Eigen::Matrix2d>& eeInv) const {
    const int mm = m();
    schur = n.ll.topLeftCorner(mm, mm);
    for (int i = 0; i < mm; ++i) schur(i, i) += lambda * std::max(n.ll(i, i), 1e-12);
    g = n.gl.head(mm);
    eeInv.resize(chunks.size());
    for (size_t k = 0; k < chunks.size(); ++k) {
      Eigen::Matrix2d ee = n.ee[k];
      for (int i = 0; i < 2; ++i) ee(i, i) += lambda * std::max(n.ee[k](i, i), 1e-12);
      eeInv[k] = ee.inverse();
      const Eigen::MatrixXd le = n.le[k].topRows(mm);
      schur -= le * eeInv[k] * le.transpose();
      g -= le * eeInv[k] * n.ge[k];
    }
  }
};

struct SideFit {
  bool ok = false;
  double cost = 0;
  Eigen::MatrixXd schur;  // undamped, at the solution: the line's information / sigma^2
};

SideFit solveSide(const SideProblem& p, double* line, std::vector<std::array<double, 2>>& levels) {
  SideFit out;
  const int mm = p.m();
  double lambda = 1e-4;
  SideProblem::Normal n, trialNormal;
  double cost = p.evaluate(line, levels, &n);
  Eigen::MatrixXd schur;
  Eigen::VectorXd g;
  std::vector<Eigen::Matrix2d> eeInv;
  // The line starts within about a pixel; 25 iterations as the Ceres version had.
  // A step is worth taking while the Gauss-Newton model says it gains more
  // than a thousandth of a unit of chi-square (sigma^2 from the cost): the line
  // then sits within a few hundredths of its standard deviation of the minimum.
  size_t pixels = 0;
  for (const Stretch* ch : p.chunks) pixels += ch->value.size();
  const double dof = std::max(1.0, static_cast<double>(pixels) - mm - 2.0 * static_cast<double>(p.chunks.size()));
  int evaluations = 1;
  for (int iter = 0; iter < 25; ++iter) {
    p.reduce(n, lambda, schur, g, eeInv);
    const Eigen::VectorXd dl = -schur.ldlt().solve(g);
    if (!dl.allFinite()) break;
    // Converged: the step would move the line by under 1e-4 px (1e-6 rad is
    // 1e-4 px at 100 px from the middle), a hundredth of its standard deviation
    // on a clean edge, or gain under 1e-3 of chi-square (-g'h / 2, the levels
    // eliminated, with the damping small); the trial is not evaluated.
    if (std::abs(dl(0)) < 1e-6 && std::abs(dl(1)) < 1e-4 && (mm < 3 || std::abs(dl(2)) < 1e-4)) break;
    if (lambda <= 1e-2 && -0.5 * g.dot(dl) <= 1e-3 * cost / dof) break;
    double trial[3] = {line[0], line[1], line[2]};
    for (int i = 0; i < mm; ++i) trial[i] += dl(i);
    if (mm == 3) trial[2] = std::max(0.05, trial[2]);
    std::vector<std::array<double, 2>> trialLevels = levels;
    for (size_t k = 0; k < p.chunks.size(); ++k) {
      const Eigen::Vector2d de = -eeInv[k] * (n.ge[k] + n.le[k].topRows(mm).transpose() * dl);
      trialLevels[k][0] += de(0);
      trialLevels[k][1] += de(1);
    }
    // The trial's normal equations with its cost: a step is nearly always
    // taken, and they are then the next step's (one pass over the pixels an
    // iteration instead of two; the iterates are the same).
    const double trialCost = p.evaluate(trial, trialLevels, &trialNormal);
    ++evaluations;
    if (std::isfinite(trialCost) && trialCost < cost) {
      const double drop = cost - trialCost;
      std::copy(trial, trial + 3, line);
      levels = trialLevels;
      cost = trialCost;
      std::swap(n, trialNormal);
      lambda = std::max(lambda / 3.0, 1e-12);
      // 1e-8 in psi is 1e-6 px along a side; the cost change as Ceres' tolerance.
      if (drop <= 1e-9 * cost || (std::abs(dl(0)) < 1e-8 && std::abs(dl(1)) < 1e-6)) break;
    } else {
      lambda *= 4.0;
      if (lambda > 1e8) break;
    }
  }
  BM_LOG(Estimation, Trace) << "side fit: " << evaluations << " evaluations";
  if (!std::isfinite(cost) || !std::isfinite(line[0]) || !std::isfinite(line[1])) return out;
  p.reduce(n, 0.0, out.schur, g, eeInv);
  out.cost = cost;
  out.ok = true;
  return out;
}

struct SideLine {
  double psi = 0, rho = 0;
  cv::Point2d mid;
  cv::Matx22d cov = cv::Matx22d::zeros();
  bool covValid = false;
  double rms = 0;
};

// n . x = rho + n . mid
void lineCoeffs(const SideLine& l, double psi, double rho, double& nx, double& ny, double& c) {
  nx = std::cos(psi);
  ny = std::sin(psi);
  c = rho + nx * l.mid.x + ny * l.mid.y;
}

bool intersectLines(const SideLine& a, const double pa[2], const SideLine& b, const double pb[2], cv::Point2d& out) {
  double ax, ay, ac, bx, by, bc;
  lineCoeffs(a, pa[0], pa[1], ax, ay, ac);
  lineCoeffs(b, pb[0], pb[1], bx, by, bc);
  const double det = ax * by - ay * bx;
  if (std::abs(det) < 1e-9) return false;
  out = {(ac * by - ay * bc) / det, (ax * bc - ac * bx) / det};
  return true;
}

}  // namespace

CornerFit fitCorners(const cv::Mat& image, const Detection& det, const PsfEstimate& psf, PsfFamily family,
                     double gaussianSigmaPx, const LensUndistortion* lens, const SampleLattice& lattice) {
  CornerFit out;
  try {
    const double gaussReach = gaussianSigmaPx > 0 ? 3.0 * gaussianSigmaPx : 0.0;
    const double supportMax = psf.rPx + psf.lPx + 0.71 + gaussReach;
    const double flat = 3.0;
    std::array<SideLine, 4> lines;
    // The detection's outline sits off the true edge by about the same amount
    // on every side (its threshold against the blur): each side starts at the
    // mean offset the sides before it were fitted at (a GN step less a side).
    double offsetSum = 0;
    int offsetCount = 0;
    for (int side = 0; side < 4; ++side) {
      const cv::Point2d a = det.cornersPx[side], b = det.cornersPx[(side + 1) % 4];
      const cv::Point2d mid = 0.5 * (a + b);
      const cv::Point2d dir = (b - a) / cv::norm(b - a);
      // Outward normal: the corners run clockwise on screen (positive area in image
      // axes), so the outside is to the left of a -> b in y-down axes.
      cv::Point2d n(dir.y, -dir.x);
      const cv::Point2d centre = applyHomography(det.markerToImage, 0, 0);
      if ((mid - centre).dot(n) < 0) n = -n;
      const double phi = std::atan2(n.y, n.x);
      // The PSF's projection is the sensor's: through a lens, the normal the
      // side has in the sensor at its middle.
      double phiSensor = phi;
      if (lens) lens->sensorScale(mid, n, &phiSensor);
      const double support = psf.rPx + psf.lPx * std::abs(std::cos(phiSensor - psf.thetaRad)) + 0.71 + gaussReach;
      const double scale = pixelsPerUnit(det.markerToImage, 0, 0);
      BandSpec spec;
      spec.originPx = mid;
      spec.normal = n;
      spec.sMinPx = -(support + flat);
      spec.sMaxPx = std::min(support + flat, (marker::kQuietHalfSide - marker::kBodyHalfSide) * scale - supportMax - 1.0);
      spec.lateralHalfWidthPx = 0.5 * cv::norm(b - a);
      spec.clearancePx = supportMax + 1.0;
      spec.lattice = lattice;
      const Obstacles obstacles = sideObstacles(det.markerToImage, det.markerId, side);
      // Split along the side into stretches with their own levels.
      std::array<Stretch, kChunksPerSide> chunks;
      const cv::Point2d t(-n.y, n.x);
      const double half = spec.lateralHalfWidthPx;
      auto keep = [&](const cv::Point2d& pos, double s, double value, const double* pixelScale) __attribute__((always_inline)) {
        const double q = (pos - mid).dot(t);
        Stretch& ch = chunks[std::clamp(static_cast<int>((q + half) / (2 * half) * kChunksPerSide), 0, kChunksPerSide - 1)];
        ch.dx.push_back(pos.x - mid.x);
        ch.dy.push_back(pos.y - mid.y);
        ch.value.push_back(value);
        ch.sMin = std::min(ch.sMin, s), ch.sMax = std::max(ch.sMax, s);
        if (pixelScale) ch.scale.push_back(*pixelScale);
      };
      if (lens) {
        const EdgeProfile band = collectBand(image, spec, obstacles, lens);
        for (size_t i = 0; i < band.value.size(); ++i) keep(band.position[i], band.s[i], band.value[i], &band.scale[i]);
      } else {
        // Straight into the stretches (no band profile in between).
        const size_t each = bandAreaPx(spec) / kChunksPerSide + 16;
        for (Stretch& ch : chunks) ch.dx.reserve(each), ch.dy.reserve(each), ch.value.reserve(each);
        const bool is16 = image.depth() == CV_16U;
        forEachBandPixel(image.size(), spec, obstacles, [&](int x, int y, double s) {
          keep(cv::Point2d(x, y), s, is16 ? image.at<uint16_t>(y, x) : image.at<uint8_t>(y, x), nullptr);
        });
      }
      double line[3] = {phi, offsetCount > 0 ? offsetSum / offsetCount : 0.0, std::max(0.5, support - 0.71)};
      const double aSide = psf.lPx * std::abs(std::cos(phiSensor - psf.thetaRad));
      const double bSide = 0.5 * std::abs(std::cos(phiSensor)), cSide = 0.5 * std::abs(std::sin(phiSensor));
      // The line's normal stays within a few mrad of phi in the fit: the pixel
      // box's projection, and so the ESF, is that of phi.
      std::optional<EsfTable> esf;
      if (family == PsfFamily::kExact)
        esf.emplace(psf.rPx, aSide, bSide, cSide, EsfTable::stepFor(psf.rPx, aSide, bSide, cSide), gaussianSigmaPx);
      SideProblem problem;
      problem.esf = esf ? &*esf : nullptr;
      std::vector<std::array<double, 2>> levels;
      size_t pixels = 0;
      for (int k = 0; k < kChunksPerSide; ++k) {
        const Stretch& ch = chunks[k];
        if (ch.value.size() < 12) continue;
        if (ch.sMin > -support || ch.sMax < support) continue;  // the edge is not crossed cleanly
        problem.chunks.push_back(&ch);
        levels.push_back({det.inkLevel, det.paperLevel});
        pixels += ch.value.size();
      }
      const int usedChunks = static_cast<int>(problem.chunks.size());
      if (usedChunks < 2) {
        out.message = "side " + std::to_string(side) + " has too few clean pixels (blur too large for the clearances)";
        return out;
      }
      const SideFit fit = solveSide(problem, line, levels);
      if (!fit.ok) {
        out.message = "the line fit of side " + std::to_string(side) + " failed";
        return out;
      }
      SideLine& sl = lines[side];
      sl.psi = line[0];
      sl.rho = line[1];
      offsetSum += line[1];
      ++offsetCount;
      sl.mid = mid;
      sl.rms = std::sqrt(2.0 * fit.cost / std::max<size_t>(1, pixels));
      out.sideRms[side] = sl.rms;
      // The line's marginal covariance: sigma^2 times the inverse of the Schur
      // complement on the line (the levels eliminated), as ceres::Covariance
      // would give for the line block.
      const int mm = problem.m();
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(fit.schur);
      const auto sv = svd.singularValues();
      if (sv(mm - 1) > 1e-12 * sv(0) && std::isfinite(sv(0))) {
        const Eigen::MatrixXd c = fit.schur.inverse();
        const double dof = std::max(1.0, static_cast<double>(pixels) - mm - 2.0 * usedChunks);
        const double s2 = 2.0 * fit.cost / dof;
        sl.cov = cv::Matx22d(c(0, 0), c(0, 1), c(1, 0), c(1, 1)) * s2;
        sl.covValid = true;
      }
    }
    // Corner i where side i-1 meets side i.
    auto cornersFrom = [&](const std::array<std::array<double, 2>, 4>& p, std::array<cv::Point2d, 4>& c) {
      for (int i = 0; i < 4; ++i) {
        const int prev = (i + 3) % 4;
        if (!intersectLines(lines[prev], p[prev].data(), lines[i], p[i].data(), c[i])) return false;
      }
      return true;
    };
    std::array<std::array<double, 2>, 4> params;
    for (int i = 0; i < 4; ++i) params[i] = {lines[i].psi, lines[i].rho};
    if (!cornersFrom(params, out.cornersPx)) {
      out.message = "two neighbouring sides are parallel";
      return out;
    }
    bool allCov = true;
    for (const auto& l : lines) allCov = allCov && l.covValid;
    if (allCov) {
      // Jacobian of the 8 corner coordinates with respect to the 8 line parameters.
      cv::Matx<double, 8, 8> jac = cv::Matx<double, 8, 8>::zeros();
      cv::Matx<double, 8, 8> lineCov = cv::Matx<double, 8, 8>::zeros();
      const double h = 1e-6;
      for (int p = 0; p < 8; ++p) {
        auto plus = params;
        plus[p / 2][p % 2] += h;
        std::array<cv::Point2d, 4> c;
        if (!cornersFrom(plus, c)) {
          allCov = false;
          break;
        }
        for (int i = 0; i < 4; ++i) {
          jac(2 * i, p) = (c[i].x - out.cornersPx[i].x) / h;
          jac(2 * i + 1, p) = (c[i].y - out.cornersPx[i].y) / h;
        }
      }
      for (int s = 0; s < 4; ++s)
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b) lineCov(2 * s + a, 2 * s + b) = lines[s].cov(a, b);
      if (allCov) {
        out.cov = jac * lineCov * jac.t();
        out.covValid = true;
      }
    }
    out.ok = true;
  } catch (const cv::Exception& e) {
    out = CornerFit{};
    out.message = std::string("OpenCV failed in the corner fit: ") + e.what();
  }
  return out;
}

namespace {

// Levenberg-Marquardt on the reprojection error of the marker's corners
// (object points in the marker plane, image points undistorted, pinhole k),
// from an IPPE solution: the rotation updated on the left, R <- exp([w]x) R,
// with the analytic Jacobian of x = R X + t projected (d x / d w = -[R X]x).
// What cv::solvePnPRefineLM does, without its per-call matrices (it took a
// tenth of the estimator's time for two solutions of four points). Returns
// the RMS reprojection error (px); `rot`, `t` updated.
double refinePoseLM(const std::array<cv::Point3d, 4>& object, const std::array<cv::Point2d, 4>& image,
                    const cv::Matx33d& k, cv::Matx33d& rot, cv::Vec3d& t) {
  constexpr size_t n = 4;
  const double fx = k(0, 0), fy = k(1, 1), cx = k(0, 2), cy = k(1, 2);
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  // Half the sum of squares at (r, tr), with the normal equations.
  auto evaluate = [&](const cv::Matx33d& r, const cv::Vec3d& tr, Mat6& jtj, Vec6& jtr) {
    double cost = 0;
    jtj.setZero(), jtr.setZero();
    for (size_t i = 0; i < n; ++i) {
      const cv::Vec3d rx = r * cv::Vec3d(object[i].x, object[i].y, object[i].z);
      const cv::Vec3d xc = rx + tr;
      if (!(xc[2] > 0)) return std::numeric_limits<double>::infinity();
      const double iz = 1.0 / xc[2];
      const double res[2] = {fx * xc[0] * iz + cx - image[i].x, fy * xc[1] * iz + cy - image[i].y};
      cost += 0.5 * (res[0] * res[0] + res[1] * res[1]);
      // d (u, v) / d xc, then by w (through -[rx]x) and t.
      const double du[3] = {fx * iz, 0.0, -fx * xc[0] * iz * iz};
      const double dv[3] = {0.0, fy * iz, -fy * xc[1] * iz * iz};
      for (const auto& [d, rr] : {std::pair{du, res[0]}, std::pair{dv, res[1]}}) {
        const cv::Vec3d g(d[0], d[1], d[2]);
        const cv::Vec3d gw = rx.cross(g);  // g . (-[rx]x w) = (rx x g) . w
        Vec6 j;
        j << gw[0], gw[1], gw[2], g[0], g[1], g[2];
        jtj.selfadjointView<Eigen::Upper>().rankUpdate(j);
        jtr += j * rr;
      }
    }
    return cost;
  };
  Mat6 jtj, trialJtj;
  Vec6 jtr, trialJtr;
  double cost = evaluate(rot, t, jtj, jtr);
  double lambda = 1e-3;
  for (int it = 0; it < 50 && std::isfinite(cost); ++it) {
    Mat6 a = jtj.selfadjointView<Eigen::Upper>();
    for (int d = 0; d < 6; ++d) a(d, d) += lambda * std::max(jtj(d, d), 1e-12);
    const Eigen::LLT<Mat6> llt(a);
    if (llt.info() != Eigen::Success) break;
    const Vec6 step = -llt.solve(jtr);
    const cv::Matx33d trialRot = rotationFromVector(cv::Vec3d(step(0), step(1), step(2))) * rot;
    const cv::Vec3d trialT = t + cv::Vec3d(step(3), step(4), step(5));
    const double trialCost = evaluate(trialRot, trialT, trialJtj, trialJtr);
    if (trialCost < cost) {
      const double drop = cost - trialCost;
      rot = trialRot, t = trialT, cost = trialCost, jtj = trialJtj, jtr = trialJtr;
      lambda = std::max(1e-12, lambda / 10.0);
      // Converged: the step moved the corners by a tiny fraction of a pixel.
      if (drop <= 1e-16 + 1e-12 * cost || step.norm() < 1e-12) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  return std::sqrt(2.0 * cost / static_cast<double>(n));
}

// The pseudo-inverse of a symmetric matrix from its eigen decomposition, as
// cv::invert's DECOMP_SVD gives it (for a symmetric matrix the singular values
// are the eigenvalues' magnitudes): false where the largest is under machine
// epsilon or the smallest is 0 (cv::invert's 0), eigenvalues under N eps times
// the largest dropped.
// (GCC 12 warns of an uninitialised AVX-512 register inside Eigen's 8 x 8
// eigensolver, a false positive of its own intrinsics header.)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
template <int N>
bool symmetricPseudoInverse(const Eigen::Matrix<double, N, N>& m, Eigen::Matrix<double, N, N>& out) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> eig(m);
  if (eig.info() != Eigen::Success) return false;
  const auto& values = eig.eigenvalues();
  const double largest = values.cwiseAbs().maxCoeff(), smallest = values.cwiseAbs().minCoeff();
  if (!(largest >= std::numeric_limits<double>::epsilon()) || !(smallest > 0)) return false;
  Eigen::Matrix<double, N, 1> inv;
  for (int i = 0; i < N; ++i)
    inv(i) = std::abs(values(i)) > N * std::numeric_limits<double>::epsilon() * largest ? 1.0 / values(i) : 0.0;
  out = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  return out.allFinite();
}
#pragma GCC diagnostic pop

}  // namespace

std::optional<Pose> solvePose(const CornerFit& corners, const CameraModel& camera, double markerSizeM) {
  try {
    const cv::Matx33d k(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
    std::array<cv::Point2d, 4> undistorted = corners.cornersPx;  // (no distortion: the corners as they are)
    if (std::any_of(camera.distortion.begin(), camera.distortion.end(), [](double c) { return c != 0.0; })) {
      const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(camera.distortion.data()));
      std::vector<cv::Point2d> image(corners.cornersPx.begin(), corners.cornersPx.end()), out;
      cv::undistortPoints(image, out, k, dist, cv::noArray(), k);
      std::copy(out.begin(), out.end(), undistorted.begin());
    }
    std::array<cv::Point3d, 4> object;
    std::array<cv::Point2d, 4> model, normalized;
    const auto unit = marker::cornersUnit();
    for (int i = 0; i < 4; ++i) {
      object[i] = cv::Point3d(unit[i].x * markerSizeM, unit[i].y * markerSizeM, 0.0);
      model[i] = cv::Point2d(object[i].x, object[i].y);
      normalized[i] = cv::Point2d((undistorted[i].x - camera.cx) / camera.fx, (undistorted[i].y - camera.cy) / camera.fy);
    }
    struct Solution {
      cv::Matx33d rot;
      cv::Vec3d tvec;
      double rmsPx = 0;
    };
    std::vector<Solution> solutions;
    for (const PlanarPose& start : planarPoses(model, normalized)) {
      Solution sol{start.rotation, start.translation, 0.0};
      sol.rmsPx = refinePoseLM(object, undistorted, k, sol.rot, sol.tvec);
      bool finite = std::isfinite(sol.rmsPx);
      for (int c = 0; c < 3; ++c) finite = finite && std::isfinite(sol.tvec[c]);
      for (double v : sol.rot.val) finite = finite && std::isfinite(v);
      if (finite) solutions.push_back(sol);
    }
    if (solutions.empty()) return std::nullopt;
    std::sort(solutions.begin(), solutions.end(), [](const Solution& a, const Solution& b) { return a.rmsPx < b.rmsPx; });
    const cv::Vec3d rvec = vectorFromRotation(solutions[0].rot), tvec = solutions[0].tvec;
    Pose pose;
    pose.rvec = rvec, pose.tvec = tvec;
    pose.reprojectionRmsPx = solutions[0].rmsPx;
    if (solutions.size() > 1) {
      Pose::Alternative alt;
      alt.rvec = vectorFromRotation(solutions[1].rot), alt.tvec = solutions[1].tvec;
      alt.reprojectionRmsPx = solutions[1].rmsPx;
      alt.rotationDifferenceRad = rotationAngleBetween(solutions[0].rot, solutions[1].rot);
      pose.alternative = alt;
      pose.ambiguityRatio = alt.reprojectionRmsPx > 0 ? pose.reprojectionRmsPx / alt.reprojectionRmsPx : 1.0;
    }
    if (corners.covValid) {
      // Gauss-Markov: cov(pose) = (J^T C^-1 J)^-1, J the projection's Jacobian (8 x 6).
      std::vector<cv::Point2d> projected;
      cv::Mat jacobian;
      cv::projectPoints(std::vector<cv::Point3d>(object.begin(), object.end()), rvec, tvec, k, cv::noArray(), projected,
                        jacobian);
      Eigen::Matrix<double, 8, 6> j;  // d(u, v) / d(rvec, tvec)
      Eigen::Matrix<double, 8, 8> c, cInv;
      for (int a = 0; a < 8; ++a) {
        for (int b = 0; b < 6; ++b) j(a, b) = jacobian.at<double>(a, b);
        for (int b = 0; b < 8; ++b) c(a, b) = corners.cov(a, b);
      }
      Eigen::Matrix<double, 6, 6> poseCov;
      if (symmetricPseudoInverse<8>(c, cInv) &&
          symmetricPseudoInverse<6>(Eigen::Matrix<double, 6, 6>(j.transpose() * cInv * j), poseCov)) {
        for (int a = 0; a < 6; ++a)
          for (int b = 0; b < 6; ++b) pose.cov(a, b) = poseCov(a, b);
        pose.covValid = true;
      }
    }
    // Both IPPE solutions refined into one pose (a frontal marker): one minimum, no alternative.
    if (pose.alternative) {
      const double rotationSd =
          pose.covValid ? std::sqrt(std::max(0.0, (pose.cov(0, 0) + pose.cov(1, 1) + pose.cov(2, 2)) / 3.0)) : 0.0;
      if (pose.alternative->rotationDifferenceRad <= std::max(1e-4, 3.0 * rotationSd)) {
        pose.alternative.reset();
        pose.ambiguityRatio = 0;
      }
    }
    if (pose.alternative && pose.covValid && corners.covValid) {
      // The corners cannot reject the alternative: its chi-square over the eight
      // corner coordinates exceeds the chosen pose's by less than 9 (three sigma),
      // with the corners' mean variance; and it is a different rotation, beyond
      // three standard deviations of the chosen one (else the covariance covers it).
      double meanVar = 0;
      for (int i = 0; i < 8; ++i) meanVar += corners.cov(i, i) / 8.0;
      const double rotationSd = std::sqrt(std::max(0.0, (pose.cov(0, 0) + pose.cov(1, 1) + pose.cov(2, 2)) / 3.0));
      const double deltaChi2 = meanVar > 0 ? 8.0 *
                                                 (std::pow(pose.alternative->reprojectionRmsPx, 2) -
                                                  std::pow(pose.reprojectionRmsPx, 2)) /
                                                 meanVar
                                           : 1e300;
      pose.ambiguous = deltaChi2 < 9.0 && pose.alternative->rotationDifferenceRad > 3.0 * rotationSd;
    }
    return pose;
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
}

}  // namespace blurmatch::estimation

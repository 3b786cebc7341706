#include "estimation/psf_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <numeric>
#include <optional>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <ceres/ceres.h>

#include "config/log.h"
#include "estimation/edge_model.h"
#include "estimation/lane_sums.h"

namespace blurmatch::estimation {
namespace {

constexpr double kPi = std::numbers::pi;

double wrapTheta(double t) {
  t = std::fmod(t, kPi);
  if (t < 0) t += kPi;
  if (t >= kPi) t -= kPi;
  return t;
}

ceres::Solver::Options lmOptions(int maxIterations) {
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = maxIterations;
  o.function_tolerance = 1e-10;
  o.gradient_tolerance = 1e-12;
  o.parameter_tolerance = 1e-10;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

// Running sums over a profile's values in order of s, about its first and
// last values so that no digits cancel: where the ESF is 0 or 1 a pixel adds
// only to its level's terms, and those come from these sums (the joint fit's
// ExactProfileCost and the paper fits both take them).
struct FlatLevelSums {
  double darkRef = 0, brightRef = 0;
  // Over the first k values of (v - darkRef) and its square (dark1[k],
  // dark2[k]); over the values from k on of (v - brightRef) and its square
  // (bright1[k], bright2[k]). The four share one allocation.
  const double *dark1 = nullptr, *dark2 = nullptr, *bright1 = nullptr, *bright2 = nullptr;
  FlatLevelSums() = default;
  explicit FlatLevelSums(const double* v, size_t n) : store_(4 * (n + 1)) {
    darkRef = n ? v[0] : 0.0, brightRef = n ? v[n - 1] : 0.0;
    double* const d1 = store_.data();
    double* const d2 = d1 + (n + 1);
    double* const b1 = d2 + (n + 1);
    double* const b2 = b1 + (n + 1);
    d1[0] = d2[0] = b1[n] = b2[n] = 0.0;
    for (size_t k = 0; k < n; ++k) {
      const double d = v[k] - darkRef, b = v[n - 1 - k] - brightRef;
      d1[k + 1] = d1[k] + d, d2[k + 1] = d2[k] + d * d;
      b1[n - 1 - k] = b1[n - k] + b, b2[n - 1 - k] = b2[n - k] + b * b;
    }
    dark1 = d1, dark2 = d2, bright1 = b1, bright2 = b2;
  }
  FlatLevelSums(const FlatLevelSums&) = delete;
  FlatLevelSums& operator=(const FlatLevelSums&) = delete;
  FlatLevelSums(FlatLevelSums&&) = default;  // (the pointers follow the vector's storage)
  FlatLevelSums& operator=(FlatLevelSums&&) = default;

 private:
  std::vector<double> store_;
};

// The exact family's model of one profile, with the analytic Jacobian of
// edge_model.h (about 5x faster than Jets here, and checked against them in
// tests/unit/test_estimation_edge_model.cpp).
// psf[0] = +-r_px (the model uses |psf[0]|: r >= 0 without a bound, whose
// projected line searches cost a third more evaluations), psf[1] = l cos(theta),
// psf[2] = l sin(theta) (px);
// edge[0] = edge offset along the normal (px), edge[1] = dark level, edge[2] = bright level.
// The motion's box widened for the disk's curvature: curvedEdgeMotionBox (edge_model.h).
class ExactProfileCost {
 public:
  // rScale: the profile's r is rScale times the fitted one (a camera model's
  // focus plane: r varies with the depth along the marker); 1: the same r.
  ExactProfileCost(const EdgeProfile& p, const GaussianNodes* gauss, double rScale = 1.0)
      : gauss_(gauss && !gauss->offsetPx.empty() ? gauss : nullptr),
        rScale_(rScale),
        cosPhi_(std::cos(p.normalRad)),
        sinPhi_(std::sin(p.normalRad)),
        b_(0.5 * std::abs(cosPhi_)),
        c_(0.5 * std::abs(sinPhi_)),
        k2_(p.curvature * p.curvature) {
    if (gauss_) table_ = GaussianBoxTable(b_, c_, gauss_->sigmaPx);
    // The samples in order of s, with the sums of their values from each end
    // (about the end's first value, so that no digits cancel): where the ESF
    // is 0 or 1 a sample adds only to its level's terms, and those come from
    // the sums. The estimator's profiles are in order already
    // (sortBySignedDistance), and are read where they are: the profile must
    // outlive the cost.
    n_ = p.s.size();
    s_ = p.s.data(), v_ = p.value.data();
    if (!std::is_sorted(p.s.begin(), p.s.end())) {
      std::vector<size_t> order(n_);
      std::iota(order.begin(), order.end(), size_t{0});
      std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return p.s[x] < p.s[y]; });
      sorted_.resize(2 * n_);
      for (size_t k = 0; k < n_; ++k) sorted_[k] = p.s[order[k]], sorted_[n_ + k] = p.value[order[k]];
      s_ = sorted_.data(), v_ = sorted_.data() + n_;
    }
    flat_ = FlatLevelSums(v_, n_);
  }
  // Moved, sorted_'s storage moves along and s_, v_ still point into it (as
  // FlatLevelSums' pointers do); a copy would point into the original's.
  ExactProfileCost(ExactProfileCost&&) noexcept = default;
  ExactProfileCost& operator=(ExactProfileCost&&) noexcept = default;
  ExactProfileCost(const ExactProfileCost&) = delete;
  ExactProfileCost& operator=(const ExactProfileCost&) = delete;

  // The profile's share of the joint fit's normal equations at (psf, edge):
  // the PSF block's J'J (pp), the cross term (pe), the edge block's (ee) and
  // the gradients J'r (gp, ge), summed sample by sample (no Jacobian stored).
  struct Normal {
    Eigen::Matrix3d pp, pe, ee;
    Eigen::Vector3d gp, ge;
    double cost = 0;  // the profile's half sum of squares there
  };
  // Half the sum of squares at (psf, edge), and `out` there. With an r scale
  // s, at (s psf[0], psf[1], psf[2]), and the derivatives by psf[0] times s.
  double normalEquations(const double* psf, const double* edge, Normal& out) const {
    if (rScale_ == 1.0) return normalEquationsAt(psf, edge, out);
    const double scaled[3] = {rScale_ * psf[0], psf[1], psf[2]};
    const double c = normalEquationsAt(scaled, edge, out);
    out.pp.row(0) *= rScale_;
    out.pp.col(0) *= rScale_;
    out.pe.row(0) *= rScale_;
    out.gp(0) *= rScale_;
    return c;
  }
  double rScale() const { return rScale_; }

 private:
  double normalEquationsAt(const double* psf, const double* edge, Normal& out) const {
    const CurvedEdgeMotionBox box = curvedEdgeMotionBox(psf[1], psf[2], cosPhi_, sinPhi_, k2_, psf[0]);
    const double a = box.halfWidth;
    const double contrast = edge[2] - edge[1];
    const double r = std::abs(psf[0]), rSign = psf[0] >= 0 ? 1.0 : -1.0;
    double pp[3][3] = {}, pe[3][3] = {}, ee[3][3] = {}, gp[3] = {}, ge[3] = {}, ss = 0;
    const EsfBoxes boxes(a, b_, c_);
    // The samples within the ESF's support of the edge (under an extra
    // Gaussian, within its reach beyond it: 6 sigma, where the blurred ESF is
    // 0 or 1 to 1e-9); those before it are dark, those after it bright.
    const size_t n = n_;
    size_t lo = 0, hi = n;
    {
      const double support = r + boxes.support + (gauss_ ? kGaussianReachSigmas * gauss_->sigmaPx : 0.0);
      lo = static_cast<size_t>(std::lower_bound(s_, s_ + n, edge[0] - support) - s_);
      hi = static_cast<size_t>(std::lower_bound(s_ + lo, s_ + n, edge[0] + support) - s_);
    }
    // In blocks of kBlock samples: the ESF and its gradient at each, then
    // the sums in partial sums (lane_sums.h).
    constexpr size_t kBlock = kEsfBlock;
    // ss, pp's upper triangle, pe, ee's upper triangle, gp, ge
    enum { kSs, kPp00, kPp01, kPp02, kPp11, kPp12, kPp22, kPe00, kPe01, kPe02, kPe10, kPe11, kPe12, kPe20, kPe21,
           kPe22, kEe00, kEe01, kEe02, kEe11, kEe12, kEe22, kGp0, kGp1, kGp2, kGe0, kGe1, kGe2, kTerms };
    alignas(64) double acc[kTerms][kSumLanes] = {};
    alignas(64) double gv[kBlock], gS[kBlock], gR[kBlock], gA[kBlock];
    const double offset = edge[0], dark = edge[1];
    const double rTerm = contrast * rSign, aR = box.dR, aX = box.dMx, aY = box.dMy;
    // Under the extra Gaussian: its table and the disk's Chebyshev nodes
    // (edge_model.h, GaussianBoxTable); a disk too wide for them, the
    // Gauss-Hermite rule (blurredEdgeSpreadBoxes).
    const int chebyshevNodes = gauss_ ? chebyshevNodesFor(r, gauss_->sigmaPx) : 0;
    for (size_t base = lo; base < hi; base += kBlock) {
      const size_t count = std::min(kBlock, hi - base);
      const double* const sv = s_ + base;
      const double* const v = v_ + base;
      if (!gauss_ && boxes.n > 0) {
        exactEdgeSpreadBlock(sv, count, offset, r, boxes, gv, gS, gR, gA);  // (the same numbers, sample by sample)
      } else if (gauss_ && chebyshevNodes <= kMaxChebyshevNodes) {
        gaussianBoxSpreadBlock(sv, count, offset, r, a, table_, chebyshevNodes, gv, gS, gR, gA);
      } else {
        for (size_t k = 0; k < count; ++k) {
          const EdgeSpreadGradient g = blurredEdgeSpreadBoxes(sv[k] - offset, r, boxes, gauss_);
          gv[k] = g.value, gS[k] = g.dS, gR[k] = g.dR, gA[k] = g.dA;
        }
      }
      auto add = [&](size_t k, int l) __attribute__((always_inline)) {
        const double value = gv[k];
        const double res = dark + contrast * value - v[k];
        const double da = contrast * gA[k];
        const double jp0 = rTerm * gR[k] + da * aR, jp1 = da * aX, jp2 = da * aY;
        const double je0 = -contrast * gS[k], je1 = 1.0 - value, je2 = value;
        acc[kSs][l] += res * res;
        acc[kPp00][l] += jp0 * jp0, acc[kPp01][l] += jp0 * jp1, acc[kPp02][l] += jp0 * jp2;
        acc[kPp11][l] += jp1 * jp1, acc[kPp12][l] += jp1 * jp2, acc[kPp22][l] += jp2 * jp2;
        acc[kPe00][l] += jp0 * je0, acc[kPe01][l] += jp0 * je1, acc[kPe02][l] += jp0 * je2;
        acc[kPe10][l] += jp1 * je0, acc[kPe11][l] += jp1 * je1, acc[kPe12][l] += jp1 * je2;
        acc[kPe20][l] += jp2 * je0, acc[kPe21][l] += jp2 * je1, acc[kPe22][l] += jp2 * je2;
        acc[kEe00][l] += je0 * je0, acc[kEe01][l] += je0 * je1, acc[kEe02][l] += je0 * je2;
        acc[kEe11][l] += je1 * je1, acc[kEe12][l] += je1 * je2, acc[kEe22][l] += je2 * je2;
        acc[kGp0][l] += jp0 * res, acc[kGp1][l] += jp1 * res, acc[kGp2][l] += jp2 * res;
        acc[kGe0][l] += je0 * res, acc[kGe1][l] += je1 * res, acc[kGe2][l] += je2 * res;
      };
      forEachInLanes(count, add);
    }
    double sum[kTerms];
    addUpLanes(acc, sum);
    ss = sum[kSs];
    pp[0][0] = sum[kPp00], pp[0][1] = sum[kPp01], pp[0][2] = sum[kPp02];
    pp[1][1] = sum[kPp11], pp[1][2] = sum[kPp12], pp[2][2] = sum[kPp22];
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) pe[k][q] = sum[kPe00 + 3 * k + q];
    ee[0][0] = sum[kEe00], ee[0][1] = sum[kEe01], ee[0][2] = sum[kEe02];
    ee[1][1] = sum[kEe11], ee[1][2] = sum[kEe12], ee[2][2] = sum[kEe22];
    for (int k = 0; k < 3; ++k) gp[k] = sum[kGp0 + k], ge[k] = sum[kGe0 + k];
    // A dark sample's residual is edge[1] - v (Jacobian (0, 1, 0) in the
    // edge, 0 in the PSF), a bright one's edge[2] - v.
    const double nd = static_cast<double>(lo), nb = static_cast<double>(n - hi);
    const double dd = edge[1] - flat_.darkRef, db = edge[2] - flat_.brightRef;
    ee[1][1] += nd, ge[1] += nd * dd - flat_.dark1[lo], ss += nd * dd * dd - 2.0 * dd * flat_.dark1[lo] + flat_.dark2[lo];
    ee[2][2] += nb, ge[2] += nb * db - flat_.bright1[hi],
        ss += nb * db * db - 2.0 * db * flat_.bright1[hi] + flat_.bright2[hi];
    for (int k = 0; k < 3; ++k) {
      for (int q = 0; q < 3; ++q) {
        out.pp(k, q) = q >= k ? pp[k][q] : pp[q][k];
        out.ee(k, q) = q >= k ? ee[k][q] : ee[q][k];
        out.pe(k, q) = pe[k][q];
      }
      out.gp(k) = gp[k], out.ge(k) = ge[k];
    }
    out.cost = 0.5 * ss;
    return out.cost;
  }

  const GaussianNodes* gauss_;  // null: no extra Gaussian
  GaussianBoxTable table_;      // with gauss_: the pixel boxes under the Gaussian
  double rScale_ = 1.0;
  double cosPhi_, sinPhi_, b_, c_, k2_;  // k2_: the edge's curvature squared
  size_t n_ = 0;
  const double *s_ = nullptr, *v_ = nullptr;  // the samples by s: the profile's, or sorted_'s
  std::vector<double> sorted_;                // a profile out of order, sorted (s, then the values)
  FlatLevelSums flat_;                        // over v_
};
using ProfileNormal = ExactProfileCost::Normal;

// Eq. 11 residual for one edge: (d_j - h(theta_j)) / sqrt(E_edge,j).
// p[0] = r_px, p[1] = l_px, p[2] = theta_rad.
struct PaperPsfResidual {
  double thetaJ, dJ, weight;
  template <typename T>
  bool operator()(const T* p, T* residual) const {
    residual[0] = (T(dJ) - paperPolarRadius(thetaJ, p[0], p[1], p[2])) * weight;
    return true;
  }
};

// Sum of squares of Eq. 7's residuals for one profile at e (r_i = i_min + (i_max - i_min) g((s_i - offset) / d) - v_i),
// and, when `jtj` is given, the normal equations J'J and J'r (analytic derivatives:
// g'(t) = 2 sqrt(1 - t^2) / pi). With `flat` (the profile in order of s) the
// pixels beyond offset +- d come from its sums.
double paperEdgeNormalEquations(const EdgeProfile& p, const double e[4], Eigen::Matrix4d* jtj, Eigen::Vector4d* jtr,
                                const FlatLevelSums* flat = nullptr) {
  double sse = 0;
  if (jtj) jtj->setZero(), jtr->setZero();
  // (a step to a non-finite edge is refused: the sums alone would be finite)
  if (!(std::isfinite(e[0]) && std::isfinite(e[1]))) return std::numeric_limits<double>::quiet_NaN();
  const double invD = 1.0 / e[0], contrast = e[3] - e[2];
  const size_t n = p.s.size();
  size_t lo = 0, hi = n;
  if (flat) {
    lo = static_cast<size_t>(std::lower_bound(p.s.begin(), p.s.end(), e[1] - e[0]) - p.s.begin());
    hi = static_cast<size_t>(std::lower_bound(p.s.begin() + lo, p.s.end(), e[1] + e[0]) - p.s.begin());
  }
  // In blocks of kBlock pixels: Eq. 7 and g' at each (without branches: a
  // loop that vectorises), then the sums in partial sums (lane_sums.h).
  constexpr size_t kBlock = 64;
  // sse, then J'J's upper triangle (00 01 02 03 11 12 13 22 23 33), then J'r
  enum { kSse, kJ00, kJ01, kJ02, kJ03, kJ11, kJ12, kJ13, kJ22, kJ23, kJ33, kR0, kR1, kR2, kR3, kTerms };
  alignas(64) double acc[kTerms][kSumLanes] = {};
  alignas(64) double gs[kBlock], dgs[kBlock], ts[kBlock];
  const double offset = e[1], dark = e[2];
  for (size_t base = lo; base < hi; base += kBlock) {
    const size_t count = std::min(kBlock, hi - base);
    const double* const sv = p.s.data() + base;
    const double* const v = p.value.data() + base;
    for (size_t k = 0; k < count; ++k) {
      const double t = (sv[k] - offset) * invD;
      const double tc = t < -1.0 ? -1.0 : (t > 1.0 ? 1.0 : t);
      const double w = std::sqrt(1.0 - tc * tc);
      const double g = 0.5 + (tc * w + detail::asinBranchFree(tc)) / kPi;  // within 2 ulp of std::asin
      gs[k] = t <= -1.0 ? 0.0 : (t >= 1.0 ? 1.0 : g);
      dgs[k] = t <= -1.0 || t >= 1.0 ? 0.0 : 2.0 * w / kPi;
      ts[k] = t;
    }
    auto add = [&](size_t k, int l) __attribute__((always_inline)) {
      const double g = gs[k], dg = dgs[k];
      const double r = dark + contrast * g - v[k];
      acc[kSse][l] += r * r;
      const double j0 = -contrast * dg * ts[k] * invD, j1 = -contrast * dg * invD, j2 = 1.0 - g, j3 = g;
      acc[kJ00][l] += j0 * j0, acc[kJ01][l] += j0 * j1, acc[kJ02][l] += j0 * j2, acc[kJ03][l] += j0 * j3;
      acc[kJ11][l] += j1 * j1, acc[kJ12][l] += j1 * j2, acc[kJ13][l] += j1 * j3;
      acc[kJ22][l] += j2 * j2, acc[kJ23][l] += j2 * j3, acc[kJ33][l] += j3 * j3;
      acc[kR0][l] += j0 * r, acc[kR1][l] += j1 * r, acc[kR2][l] += j2 * r, acc[kR3][l] += j3 * r;
    };
    forEachInLanes(count, add);
  }
  double sum[kTerms];
  addUpLanes(acc, sum);
  sse += sum[kSse];
  if (jtj) {
    *jtj << sum[kJ00], sum[kJ01], sum[kJ02], sum[kJ03], 0, sum[kJ11], sum[kJ12], sum[kJ13], 0, 0, sum[kJ22],
        sum[kJ23], 0, 0, 0, sum[kJ33];
    *jtr << sum[kR0], sum[kR1], sum[kR2], sum[kR3];
  }
  if (flat) {
    // Below: r = i_min - v, J = (0, 0, 1, 0); above: r = i_max - v, J = (0, 0, 0, 1).
    const double nd = static_cast<double>(lo), nb = static_cast<double>(n - hi);
    const double dd = e[2] - flat->darkRef, db = e[3] - flat->brightRef;
    sse += nd * dd * dd - 2.0 * dd * flat->dark1[lo] + flat->dark2[lo];
    sse += nb * db * db - 2.0 * db * flat->bright1[hi] + flat->bright2[hi];
    if (jtj) {
      (*jtj)(2, 2) += nd, (*jtr)(2) += nd * dd - flat->dark1[lo];
      (*jtj)(3, 3) += nb, (*jtr)(3) += nb * db - flat->bright1[hi];
    }
  }
  if (jtj)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < a; ++b) (*jtj)(a, b) = (*jtj)(b, a);
  return sse;
}

// Levenberg-Marquardt on Eq. 7 for one profile (4 parameters, d >= 0.05): the same
// minimiser as Ceres' LM, without its per-problem overhead (a tenth of the time
// for these 30-100 residual problems). Returns the final sum of squares; e is updated.
double levenbergMarquardtPaperEdge(const EdgeProfile& p, double e[4], int maxIterations, double relativeTolerance) {
  Eigen::Matrix4d jtj;
  Eigen::Vector4d jtr;
  std::optional<FlatLevelSums> flatSums;
  if (std::is_sorted(p.s.begin(), p.s.end())) flatSums.emplace(p.value.data(), p.value.size());
  const FlatLevelSums* flat = flatSums ? &*flatSums : nullptr;
  double sse = paperEdgeNormalEquations(p, e, &jtj, &jtr, flat);
  double lambda = 1e-4;
  for (int it = 0; it < maxIterations && std::isfinite(sse); ++it) {
    Eigen::Matrix4d a = jtj;
    for (int k = 0; k < 4; ++k) a(k, k) += lambda * std::max(jtj(k, k), 1e-12);
    const Eigen::Vector4d step = a.ldlt().solve(-jtr);
    double trial[4];
    for (int k = 0; k < 4; ++k) trial[k] = e[k] + step(k);
    trial[0] = std::max(trial[0], 0.05);
    // The trial with its normal equations: most steps are taken, and then
    // they are the next step's.
    Eigen::Matrix4d trialJtj;
    Eigen::Vector4d trialJtr;
    const double trialSse = paperEdgeNormalEquations(p, trial, &trialJtj, &trialJtr, flat);
    if (std::isfinite(trialSse) && trialSse <= sse) {
      const double decrease = sse - trialSse;
      std::copy(trial, trial + 4, e);
      sse = trialSse, jtj = trialJtj, jtr = trialJtr;
      lambda = std::max(lambda * 0.3, 1e-9);
      if (decrease <= relativeTolerance * sse || step.norm() < 1e-10) break;
    } else {
      lambda *= 10;
      if (lambda > 1e8) break;
    }
  }
  return sse;
}

}  // namespace

const char* psfFamilyName(PsfFamily family) { return family == PsfFamily::kPaper ? "paper" : "exact"; }

bool parsePsfFamily(const std::string& name, PsfFamily& out) {
  if (name == "exact") out = PsfFamily::kExact;
  else if (name == "paper") out = PsfFamily::kPaper;
  else return false;
  return true;
}

double exactSupportPx(const PsfEstimate& psf, double phiRad) {
  return psf.rPx + psf.lPx * std::abs(std::cos(phiRad - psf.thetaRad));
}

namespace {
// A converged paper-edge fit of `pixels` samples: e = (d, offset, i_min, i_max).
PaperEdgeFit paperEdgeFitAt(const double e[4], double sse, size_t pixels) {
  PaperEdgeFit out;
  out.ok = true;
  out.pixels = static_cast<int>(pixels);
  out.dPx = e[0];
  out.offsetPx = e[1];
  out.iMin = e[2];
  out.iMax = e[3];
  out.sse = sse;
  return out;
}
}  // namespace

PaperEdgeFit fitPaperEdge(const EdgeProfile& profile, double relativeTolerance) {
  PaperEdgeFit out;
  const size_t n = profile.s.size();
  out.pixels = static_cast<int>(n);
  if (n < 8) return out;
  // Grid start: for each (offset, d) the levels follow by linear least squares.
  // The samples sorted by s: Eq. 7 is 0 below off - d and 1 above off + d, so
  // only those between are evaluated, the rest come from sums over the sorted values.
  double best = std::numeric_limits<double>::infinity();
  double e[4] = {1, 0, 0, 0};
  std::vector<std::pair<double, double>> sorted(n);  // (s, value)
  for (size_t i = 0; i < n; ++i) sorted[i] = {profile.s[i], profile.value[i]};
  if (!std::is_sorted(profile.s.begin(), profile.s.end())) std::sort(sorted.begin(), sorted.end());
  const double sMin = sorted.front().first, sMax = sorted.back().first;
  const double dMaxGrid = std::max(1.0, 0.9 * std::min(sMax, -sMin));
  double svv = 0, sv = 0;
  std::vector<double> valueAbove(n + 1, 0.0);  // sum of the values from index i on
  for (size_t i = n; i-- > 0;) valueAbove[i] = valueAbove[i + 1] + sorted[i].second;
  for (const auto& [si, vi] : sorted) svv += vi * vi, sv += vi;
  const double s1 = static_cast<double>(n);
  auto firstAtLeast = [&](double x) {
    return static_cast<size_t>(
        std::lower_bound(sorted.begin(), sorted.end(), x, [](const auto& a, double b) { return a.first < b; }) -
        sorted.begin());
  };
  for (double off = -2.0; off <= 2.0; off += 0.5) {
    for (double d = 0.6; d <= dMaxGrid * 1.0001; d *= 1.35) {
      const size_t first = firstAtLeast(off - d), last = std::max(first, firstAtLeast(std::nextafter(off + d, 1e300)));
      // Above off + d: g = 1.
      const double above = static_cast<double>(n - last);
      double sgg = above, sg = above, sgv = valueAbove[last];
      for (size_t i = first; i < last; ++i) {
        const double g = paperEdgeSpreadValue(sorted[i].first - off, d);
        sgg += g * g;
        sg += g;
        sgv += g * sorted[i].second;
      }
      // v = lo + (hi - lo) g = lo + c g
      const double det = s1 * sgg - sg * sg;
      if (std::abs(det) < 1e-9) continue;
      const double lo = (sgg * sv - sg * sgv) / det;
      const double c = (s1 * sgv - sg * sv) / det;
      // The least-squares residual from the normal equations (no second pass).
      const double sse = svv - lo * sv - c * sgv;
      if (sse < best) {
        best = sse;
        e[0] = d;
        e[1] = off;
        e[2] = lo;
        e[3] = lo + c;
      }
    }
  }
  if (!(e[3] > e[2])) return out;  // no dark-to-bright edge
  const double sse = levenbergMarquardtPaperEdge(profile, e, 40, relativeTolerance);
  if (!std::isfinite(sse) || !(e[3] > e[2]) || !std::isfinite(e[0])) return out;
  return paperEdgeFitAt(e, sse, n);
}

PaperEdgeFit fitPaperEdgeFrom(const EdgeProfile& profile, const PaperEdgeFit& neighbour, double relativeTolerance) {
  const size_t n = profile.s.size();
  if (!neighbour.ok || n < 8 || neighbour.pixels < 8) return fitPaperEdge(profile, relativeTolerance);
  double e[4] = {neighbour.dPx, neighbour.offsetPx, neighbour.iMin, neighbour.iMax};
  const double sse = levenbergMarquardtPaperEdge(profile, e, 40, relativeTolerance);
  if (!std::isfinite(sse) || !(e[3] > e[2]) || !std::isfinite(e[0]) || e[0] <= 0.0501)
    return fitPaperEdge(profile, relativeTolerance);
  return paperEdgeFitAt(e, sse, n);
}

int refitOutlyingPaperEdges(const std::vector<EdgeProfile>& profiles, std::vector<PaperEdgeFit>& fits,
                            const std::vector<size_t>& which, double relativeTolerance) {
  std::vector<double> perPixel;
  for (const PaperEdgeFit& f : fits)
    if (f.ok && f.pixels > 0) perPixel.push_back(f.sse / f.pixels);
  if (perPixel.size() < 3) return 0;
  std::nth_element(perPixel.begin(), perPixel.begin() + perPixel.size() / 2, perPixel.end());
  const double limit = 2.0 * perPixel[perPixel.size() / 2];
  int refitted = 0;
  for (size_t j : which) {
    if (!fits[j].ok || !(fits[j].sse / fits[j].pixels > limit)) continue;
    const PaperEdgeFit grid = fitPaperEdge(profiles[j], relativeTolerance);
    ++refitted;
    if (grid.ok && grid.sse < fits[j].sse) fits[j] = grid;
  }
  return refitted;
}

PsfFitResult fitPaperPsf(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& fits) {
  PsfFitResult out;
  std::vector<size_t> used;
  for (size_t j = 0; j < fits.size(); ++j)
    if (fits[j].ok) used.push_back(j);
  if (used.size() < 6) {
    out.message = "fewer than 6 edge profiles could be fitted";
    return out;
  }
  // Start: r the smallest width, r + l the largest, theta where it is largest.
  double dMin = 1e300, dMax = -1e300, thetaStart = 0;
  for (size_t j : used) {
    dMin = std::min(dMin, fits[j].dPx);
    if (fits[j].dPx > dMax) {
      dMax = fits[j].dPx;
      thetaStart = profiles[j].normalRad;
    }
  }
  double p[3] = {std::max(0.1, dMin), std::max(0.05, dMax - dMin), thetaStart};
  ceres::Problem problem;
  for (size_t j : used) {
    const double weight = 1.0 / std::sqrt(std::max(fits[j].sse, 1e-9));
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PaperPsfResidual, 1, 3>(
                                 new PaperPsfResidual{profiles[j].normalRad, fits[j].dPx, weight}),
                             nullptr, p);
  }
  problem.SetParameterLowerBound(p, 0, 0.01);
  problem.SetParameterLowerBound(p, 1, 0.0);
  ceres::Solver::Summary summary;
  ceres::Solve(lmOptions(100), &problem, &summary);
  if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
    out.message = "the Eq. 11 fit returned non-finite values";
    return out;
  }
  out.ok = true;
  out.psf.rPx = p[0];
  out.psf.lPx = p[1];
  out.psf.thetaRad = wrapTheta(p[2]);
  {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{p, p}};
    if (cov.Compute(blocks, &problem)) {
      double c[9];
      cov.GetCovarianceBlock(p, p, c);
      const double dof = std::max(1.0, static_cast<double>(used.size()) - 3.0);
      const double scale = 2.0 * summary.final_cost / dof;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) out.psf.cov[a][b] = c[3 * a + b] * scale;
      out.psf.covValid = true;
    }
  }
  double sumSq = 0;
  int count = 0;
  for (size_t j : used) {
    EdgeReport e;
    e.normalRad = profiles[j].normalRad;
    e.widthPx = fits[j].dPx;
    e.rms = std::sqrt(fits[j].sse / std::max(1, fits[j].pixels));
    e.offsetPx = fits[j].offsetPx;
    e.inkLevel = fits[j].iMin;
    e.paperLevel = fits[j].iMax;
    out.edges.push_back(e);
    sumSq += fits[j].sse;
    count += fits[j].pixels;
  }
  out.rmsLevels = std::sqrt(sumSq / std::max(1, count));
  return out;
}

namespace {
struct MomentStart {
  double r = 0, l = 0, theta = 0;
};
// Start from the second moments: a disk of radius d has variance d^2/4, and the
// exact PSF across phi has r^2/4 + l^2 cos^2(phi - theta)/3 + 1/12, which is
// linear in (A, B, C) = (r^2/4 + l^2/6, l^2/6 cos 2 theta, l^2/6 sin 2 theta).
MomentStart momentStart(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& start,
                        const std::vector<size_t>& used) {
  double ata[3][3] = {}, atb[3] = {};
  for (size_t j : used) {
    const double phi = profiles[j].normalRad;
    const double row[3] = {1.0, std::cos(2 * phi), std::sin(2 * phi)};
    const double y = start[j].dPx * start[j].dPx / 4.0 - 1.0 / 12.0;
    for (int a = 0; a < 3; ++a) {
      atb[a] += row[a] * y;
      for (int b = 0; b < 3; ++b) ata[a][b] += row[a] * row[b];
    }
  }
  cv::Matx33d m(ata[0][0], ata[0][1], ata[0][2], ata[1][0], ata[1][1], ata[1][2], ata[2][0], ata[2][1], ata[2][2]);
  cv::Vec3d abc;
  cv::solve(m, cv::Vec3d(atb[0], atb[1], atb[2]), abc, cv::DECOMP_SVD);
  const double l2 = 6.0 * std::hypot(abc[1], abc[2]);
  MomentStart ms;
  ms.l = std::max(0.3, std::sqrt(std::max(0.0, l2)));
  ms.r = std::max(0.3, std::sqrt(std::max(0.0, 4.0 * (abc[0] - l2 / 6.0))));
  ms.theta = 0.5 * std::atan2(abc[2], abc[1]);
  return ms;
}
}  // namespace

double momentSupportPx(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& fits) {
  std::vector<size_t> used;
  for (size_t j = 0; j < fits.size(); ++j)
    if (fits[j].ok) used.push_back(j);
  if (used.size() < 6) return std::nan("");
  const MomentStart ms = momentStart(profiles, fits, used);
  return ms.r + ms.l + 0.71;
}

namespace {

// Levenberg-Marquardt's damping by Nielsen's rule, for the joint fit and the
// restricted fits: after a taken step it follows how well the Gauss-Newton
// model predicted the drop (rho near 1: less damping; rho small: more),
// after a refused one it grows by a doubling factor. A fixed third down and
// four times up made the fits hunt theta where l is small.
struct NielsenDamping {
  double lambda = 1e-4, nu = 2.0;
  void taken(double drop, double predicted) {
    const double rho = predicted > 0 ? drop / predicted : 1.0;
    lambda = std::clamp(lambda * std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3)), 1e-12, 1e8);
    nu = 2.0;
  }
  // False once the damping is past any use.
  bool refused() {
    lambda *= nu;
    nu *= 2.0;
    return lambda <= 1e8;
  }
};

// The motion stepped as (t, theta), l = sqrt(t), t >= kTFloor (l = 0.01 px, a
// width change of 1e-5 px). In (l cos theta, l sin theta) the residuals are
// quadratic in l near l = 0 (the widths grow with l squared): Gauss-Newton's
// J'J vanishes there, its steps are refused and the fits crawled (30 to 60
// iterations on a frame without motion). In t they are linear. At l = 0 the
// ESF drops the motion's box, and with it the gradient in t: hence the floor.
// Writes (l cos theta, l sin theta) to m and d m / d (t, theta) to the 2 x 2
// block of `jac` at (row, col).
constexpr double kTFloor = 1e-4;
template <typename Jac>
void motionFromT(double t, double theta, double* m, Jac& jac, int row, int col) {
  const double l = std::sqrt(std::max(kTFloor, t)), ct = std::cos(theta), st = std::sin(theta);
  m[0] = l * ct, m[1] = l * st;
  jac(row, col) = 0.5 * ct / l, jac(row + 1, col) = 0.5 * st / l;
  jac(row, col + 1) = -l * st, jac(row + 1, col + 1) = l * ct;
}

// A point of the joint cost with its normal equations there: where a fit
// ended, for the next one to start from without evaluating its start.
struct FitPoint {
  std::vector<std::array<double, 3>> edge;  // by profile (as fitExactPsf's `edge`)
  std::vector<ProfileNormal> normal;        // by used profile, at (psf, edge)
  std::array<double, 3> psf{};
  double cost = std::numeric_limits<double>::quiet_NaN();
};

// The joint cost minimised with the PSF restricted to psf = map(q), q the K
// free parameters (Jacobian T = d psf / d q, 3 x K), every profile's edge
// refit: Gauss-Newton on the same normal equations (J_q = J_psf T), damped.
// `q` starts where given, with the edges of `at`, and ends at the minimum
// found, with `at` the point there. Where `at` holds its normal equations
// (a fit that ended nearby, at another held value), the first step is taken
// from them, moved to map(q) by the quadratic model, instead of from an
// evaluation at the start: the held values of the intervals' searches are
// close to each other, and that step lands where one evaluation more would.
// It stops when a step's predicted gain is at most `tolerance`, without
// evaluating that step, or when a step gains at most that; with `baseCost`,
// the tolerance is also at least 0.2 % of the cost's rise above it (a rise
// far above the intervals' 3.84 is needed to a few digits, not to 1e-3).
// Fixed sizes throughout, and the per-profile blocks allocated once.
// `floor`: q(0) is bounded below at it (a step past it stops there); a step
// that the bound leaves with nothing to do ends the fit. NaN: no bound.
template <int K, typename Map>
double restrictedCost(const std::vector<ExactProfileCost>& costs, const std::vector<size_t>& used, FitPoint& at,
                      Eigen::Matrix<double, K, 1>& q, const Map& map, double tolerance, double baseCost,
                      double floor = std::numeric_limits<double>::quiet_NaN()) {
  using VecK = Eigen::Matrix<double, K, 1>;
  using MatK = Eigen::Matrix<double, K, K>;
  using Jac = Eigen::Matrix<double, 3, K>;
  using QE = Eigen::Matrix<double, K, 3>;
  const size_t m = used.size();
  std::vector<ExactProfileCost::Normal> normal(m), trialNormal(m);
  std::array<double, 3> psf, trialPsf;
  Jac t, trialT;
  auto total = [&](const VecK& x, const std::vector<std::array<double, 3>>& e,
                   std::vector<ExactProfileCost::Normal>& out,
                   std::array<double, 3>& p, Jac& jac) {
    map(x, p.data(), jac);
    double c = 0;
    for (size_t j = 0; j < m; ++j) c += costs[j].normalEquations(p.data(), e[used[j]].data(), out[j]);
    return c;
  };
  std::vector<std::array<double, 3>> edge = std::move(at.edge);
  double cost = 0;
  int evaluations = 0;
  // From the model: the start's normal equations moved by the change of the
  // PSF, shift = map(q) - at.psf (its gradients g + H shift; J'J as it is).
  bool fromModel = at.normal.size() == m && std::isfinite(at.cost);
  double modelAtStart = at.cost;  // the model's cost at map(q)
  if (fromModel) {
    map(q, psf.data(), t);
    const Eigen::Vector3d shift(psf[0] - at.psf[0], psf[1] - at.psf[1], psf[2] - at.psf[2]);
    normal = at.normal;
    for (auto& n : normal) {
      modelAtStart += n.gp.dot(shift) + 0.5 * shift.dot(n.pp * shift);
      n.gp.noalias() += n.pp * shift;
      n.ge.noalias() += n.pe.transpose() * shift;
    }
  } else {
    cost = total(q, edge, normal, psf, t);
    evaluations = 1;
  }
  NielsenDamping damping;
  std::vector<Eigen::Matrix3d> eeInv(m);
  std::vector<QE> qe(m);
  std::vector<std::array<double, 3>> trialEdge = edge;
  for (int it = 0; it < 30 && std::isfinite(cost); ++it) {
    MatK schur = MatK::Zero();
    VecK b = VecK::Zero();
    for (size_t j = 0; j < m; ++j) {
      schur.noalias() += t.transpose() * normal[j].pp * t;
      qe[j].noalias() = t.transpose() * normal[j].pe;
      b.noalias() += t.transpose() * normal[j].gp;
    }
    const MatK ppq = schur;  // undamped, for the model's predicted decrease
    const VecK gq = b;
    const double lambda = damping.lambda;
    for (int a = 0; a < K; ++a) schur(a, a) += lambda * std::clamp(schur(a, a), 1e-6, 1e32);
    for (size_t j = 0; j < m; ++j) {
      Eigen::Matrix3d ee = normal[j].ee;
      for (int a = 0; a < 3; ++a) ee(a, a) += lambda * std::clamp(normal[j].ee(a, a), 1e-6, 1e32);
      eeInv[j] = ee.inverse();
      schur.noalias() -= qe[j] * eeInv[j] * qe[j].transpose();
      b.noalias() -= qe[j] * eeInv[j] * normal[j].ge;
    }
    VecK dq = -schur.ldlt().solve(b);
    bool stop = !dq.allFinite();
    if (!stop && q(0) + dq(0) < floor) {  // false without a bound
      if (q(0) <= floor) stop = true;      // at the bound, and the step points past it: the minimum is there
      else dq *= (floor - q(0)) / dq(0);   // shortened to reach the bound (the edges' step with it)
    }
    if (stop) {
      if (!fromModel) break;
      fromModel = false;  // evaluated at the start instead
      cost = total(q, edge, normal, psf, t);
      ++evaluations;
      continue;
    }
    const VecK trialQ = q + dq;
    double predicted = -(gq.dot(dq) + 0.5 * dq.dot(ppq * dq));  // as in fitExactPsf
    for (size_t j = 0; j < m; ++j) {
      const Eigen::Vector3d qeDq = qe[j].transpose() * dq;
      const Eigen::Vector3d de = -eeInv[j] * (normal[j].ge + qeDq);
      for (int a = 0; a < 3; ++a) trialEdge[used[j]][a] = edge[used[j]][a] + de(a);
      predicted -= normal[j].ge.dot(de) + qeDq.dot(de) + 0.5 * de.dot(normal[j].ee * de);
    }
    // Converged: the step would gain at most the tolerance (with the damping
    // small, the Gauss-Newton model's own prediction).
    const double tol = std::isnan(baseCost) ? tolerance : std::max(tolerance, 2e-3 * (cost - baseCost));
    if (!fromModel && predicted <= tol && lambda <= 1e-2) break;
    const double trialCost = total(trialQ, trialEdge, trialNormal, trialPsf, trialT);
    ++evaluations;
    if (fromModel) {
      // The model's step is the start: there is no cost at q to compare it
      // with. Where the model missed the cost there by more than half the
      // change it predicted (a held value far from the start's), or the cost
      // is not finite, the start is evaluated too and the lower of the two
      // kept.
      fromModel = false;
      const double modelTrial = modelAtStart - predicted;
      const bool trusted = std::isfinite(trialCost) &&
                           trialCost <= modelTrial + 0.5 * std::abs(modelTrial - at.cost) + 10.0 * tolerance;
      if (!trusted) {
        cost = total(q, edge, normal, psf, t);
        ++evaluations;
      }
      if (std::isfinite(trialCost) && !(cost <= trialCost && !trusted)) {
        q = trialQ, edge.swap(trialEdge), normal.swap(trialNormal), psf = trialPsf, t = trialT, cost = trialCost;
      }
      continue;
    }
    if (std::isfinite(trialCost) && trialCost < cost) {
      const double drop = cost - trialCost;
      q = trialQ;
      for (size_t j : used) edge[j] = trialEdge[j];
      cost = trialCost;
      normal.swap(trialNormal);
      psf = trialPsf;
      t = trialT;
      damping.taken(drop, predicted);
      if (drop <= tol) break;
    } else if (!damping.refused()) {
      break;
    }
  }
  BM_LOG(Estimation, Trace) << "restricted fit (" << K << " free" << (std::isnan(floor) ? "" : ", t floored") << "): "
                            << evaluations << " evaluations";
  at.edge = std::move(edge);
  at.normal.swap(normal);
  at.psf = psf;
  at.cost = cost;
  return cost;
}

// Chi-square rises of 3.84 (1 degree of freedom, 95 %) bound the profile intervals.
constexpr double kChi2_95 = 3.84;
constexpr double kZ95 = 1.96;

PsfInterval95 exactIntervals(const std::vector<ExactProfileCost>& costs, const std::vector<size_t>& used,
                             const FitPoint& fitPoint, double sigma2, const PsfEstimate& est) {
  PsfInterval95 out;
  const double costAtFit = fitPoint.cost;
  if (!(sigma2 > 0) || !std::isfinite(costAtFit)) return out;
  const double sdR = est.covValid ? std::sqrt(std::max(0.0, est.cov[0][0])) : 0.0;
  const double sdL = est.covValid ? std::sqrt(std::max(0.0, est.cov[1][1])) : 0.0;
  const double sdT = est.covValid ? std::sqrt(std::max(0.0, est.cov[2][2])) : 0.0;
  const double* psfAtFit = fitPoint.psf.data();
  const double r0 = std::abs(psfAtFit[0]), theta0 = std::atan2(psfAtFit[2], psfAtFit[1]);
  // Each restricted fit stops when a step gains less than a thousandth of a
  // unit of chi-square: the rises are compared with 3.84.
  const double tolerance = 1e-3 * sigma2 / 2.0;
  // Each restricted fit starts at the fit or where the last one of its
  // parameter ended, whichever was held nearer (the searches' held values are
  // close to each other), from the normal equations there (restrictedCost).
  struct Warm {
    FitPoint at;
    Eigen::Vector2d q;
    double held = std::numeric_limits<double>::quiet_NaN();
  };
  std::array<Warm, 2> warm;
  const double l0 = std::hypot(psfAtFit[1], psfAtFit[2]);
  // The chi-square rise at a held value of l (which 1) or r (which 0).
  auto rise = [&](int which, double v) {
    double c = 0;
    if (which == 1 && v == 0.0) {
      FitPoint at = fitPoint;
      Eigen::Matrix<double, 1, 1> q;
      q << r0;
      c = restrictedCost<1>(costs, used, at, q, [](const Eigen::Matrix<double, 1, 1>& x, double* p, auto& t) {
        p[0] = x(0), p[1] = 0, p[2] = 0;
        t.setZero();
        t(0, 0) = 1;
      }, tolerance, costAtFit);
      return std::max(0.0, 2.0 * (c - costAtFit) / sigma2);
    }
    Warm& w = warm[which];
    const double atFit = which == 1 ? l0 : r0;
    if (!(std::abs(v - w.held) < std::abs(v - atFit))) {  // NaN: no fit of this parameter yet
      w.at = fitPoint;
      w.q = which == 1 ? Eigen::Vector2d(r0, theta0) : Eigen::Vector2d(std::max(kTFloor, l0 * l0), theta0);
      w.held = atFit;
    }
    FitPoint at = w.at;
    Eigen::Vector2d q = w.q;
    if (which == 1) {
      c = restrictedCost<2>(costs, used, at, q, [v](const Eigen::Vector2d& x, double* p, auto& t) {
        p[0] = x(0), p[1] = v * std::cos(x(1)), p[2] = v * std::sin(x(1));
        t.setZero();
        t(0, 0) = 1, t(1, 1) = -v * std::sin(x(1)), t(2, 1) = v * std::cos(x(1));
      }, tolerance, costAtFit);
    } else {
      // r held, the motion free as (t, theta) (motionFromT).
      c = restrictedCost<2>(costs, used, at, q, [v](const Eigen::Vector2d& x, double* p, auto& t) {
        t.setZero();
        p[0] = v;
        motionFromT(x(0), x(1), p + 1, t, 1, 0);
      }, tolerance, costAtFit, kTFloor);
    }
    if (std::isfinite(c)) w.at = std::move(at), w.q = q, w.held = v;
    BM_LOG(Estimation, Trace) << "interval of " << (which ? "l" : "r") << ": held at " << v << ", chi-square rise "
                              << 2.0 * (c - costAtFit) / sigma2;
    return std::max(0.0, 2.0 * (c - costAtFit) / sigma2);
  };
  // h(v) = sqrt(rise(v)) - 1.96 is nearly linear in v away from the estimate
  // (the chi-square nearly quadratic). For l, where it is profiled (under a
  // pixel or near 0), the widths grow with l^2 (with t = l^2, as the fits step
  // it), and h is nearly linear in t instead: the search runs in w = v^2 for l
  // and w = v for r. Its zero, the interval's end, by Brent's method from a
  // bracket (h(in) < 0 < h(out)): inverse quadratic interpolation through the
  // last three points, the secant, bisection where they would not shrink the
  // bracket fast enough; to |h| < 0.01 (a rise within 0.04 of 3.84), a
  // bracket of 0.001 px, or a probe whose secant puts the zero within 0.0005
  // px of it (isEnd; the outward probes stop there too). Regula falsi with the Illinois rule in v took a probe
  // more on most ends, and up to six more where l is near 0.
  auto valueOf = [](int which, double w) { return which == 1 ? std::sqrt(std::max(0.0, w)) : w; };
  auto searchOf = [](int which, double v) { return which == 1 ? v * v : v; };
  auto h = [&](int which, double w) { return std::sqrt(rise(which, valueOf(which, w))) - kZ95; };
  constexpr double kTolPx = 1e-3, kTolH = 0.01;
  // A probe at w is the end when |h| < kTolH, or when the zero, along the
  // secant through it (slope dh/dw), is within kTolPx / 2 of it: where the
  // sd is small, |h| = 0.03 is a ten-thousandth of a pixel.
  auto isEnd = [&](int which, double w, double hw, double slope) {
    if (std::abs(hw) < kTolH) return true;
    if (!(slope > 0)) return false;
    const double errW = std::abs(hw) / slope;
    return (which == 1 ? errW / (2.0 * std::max(0.01, valueOf(which, w))) : errW) < 0.5 * kTolPx;
  };
  auto zero = [&](int which, double in, double hIn, double outW, double hOut) {
    double a = in, fa = hIn, b = outW, fb = hOut, c = a, fc = fa, d = b - a, e = d;
    for (int k = 0; k < 12; ++k) {
      if (std::abs(fc) < std::abs(fb)) {  // b the best so far, c across the zero from it
        a = b, b = c, c = a;
        fa = fb, fb = fc, fc = fa;
      }
      // 0.5e-3 px in v; in w = v^2, 2 v times that
      const double tol = 0.5 * kTolPx * (which == 1 ? 2.0 * std::max(0.01, valueOf(which, b)) : 1.0);
      const double half = 0.5 * (c - b);
      if (std::abs(half) <= tol || isEnd(which, b, fb, std::abs((fc - fb) / (c - b)))) return valueOf(which, b);
      if (std::abs(e) >= tol && std::abs(fa) > std::abs(fb)) {
        double p, q;
        const double sr = fb / fa;
        if (a == c) {  // two points: the secant
          p = 2.0 * half * sr;
          q = 1.0 - sr;
        } else {  // three: inverse quadratic interpolation
          const double qa = fa / fc, rb = fb / fc;
          p = sr * (2.0 * half * qa * (qa - rb) - (b - a) * (rb - 1.0));
          q = (qa - 1.0) * (rb - 1.0) * (sr - 1.0);
        }
        if (p > 0) q = -q;
        else p = -p;
        if (2.0 * p < std::min(3.0 * half * q - std::abs(tol * q), std::abs(e * q))) {
          e = d;
          d = p / q;
        } else {
          d = e = half;
        }
      } else {
        d = e = half;
      }
      a = b, fa = fb;
      b += std::abs(d) > tol ? d : (half > 0 ? tol : -tol);
      fb = h(which, b);
      if ((fb > 0) == (fc > 0)) c = a, fc = fa, d = e = b - a;
    }
    return valueOf(which, b);
  };
  // [lo, hi] of {v >= 0: rise(v) <= 3.84} around the estimate x (rise(x) = 0).
  // Each end outwards from x: the first step to the covariance's bound, then by
  // the line through (x, -1.96) and the last point (in w), at most four times
  // as far, and then the zero between. The first step is at most half a pixel;
  // near the bound (within 4 sd) the covariance's sd says little and the step
  // is at least 0.05 px; away from it the rise there is close to 3.84, and a
  // longer step only adds probes. The lower end starts at the bound itself
  // (held at 0: the whole interval reaches it when the rise there is under
  // 3.84), unless x is more than 10 sd above it: a rise of about 100 there.
  auto profile = [&](int which, double x, double sd) {
    std::array<double, 2> iv{0, 0};
    const bool trusted = sd > 0 && x > 4.0 * sd;
    const double step = std::clamp(sd > 0 ? kZ95 * sd : 0.1, trusted ? 2e-3 : 0.05, 0.5);
    const double xw = searchOf(which, x);
    auto outwards = [&](double dir) {
      double in = xw, hIn = -kZ95;
      double outW = searchOf(which, std::max(0.0, x + dir * step)), hOut = h(which, outW);
      // (a probe within the zero finder's tolerance of the zero is the end)
      for (int k = 0; k < 8 && hOut <= 0 && !isEnd(which, outW, hOut, (hOut - hIn) / std::abs(outW - in)) &&
                      !(dir < 0 && outW <= 0.0);
           ++k) {
        in = outW, hIn = hOut;
        const double dist = std::abs(outW - xw);
        const double reach = dist * (kZ95 / (hOut + kZ95)) * 1.05;  // hOut > -1.96: rise > 0
        outW = xw + dir * std::min(hOut + kZ95 > 0 ? reach : 4.0 * dist, 4.0 * dist);
        if (dir < 0) outW = std::max(0.0, outW);
        hOut = h(which, outW);
      }
      if (hOut <= 0 || isEnd(which, outW, hOut, (hOut - hIn) / std::abs(outW - in))) return valueOf(which, outW);
      return zero(which, in, hIn, outW, hOut);
    };
    if (sd > 0 && x > 10.0 * sd) {
      iv[0] = outwards(-1.0);
    } else {
      const double h0 = h(which, 0.0);
      iv[0] = h0 <= 0 ? 0.0 : zero(which, xw, -kZ95, 0.0, h0);
    }
    iv[1] = outwards(1.0);
    return iv;
  };
// Near a bound (within 4 sd, or under a pixel) the profile; else the covariance.
  const bool rNear = !est.covValid || est.rPx < std::max(1.0, 4.0 * sdR);
  const bool lNear = !est.covValid || est.lPx < std::max(1.0, 4.0 * sdL);
  out.rProfiled = rNear, out.lProfiled = lNear;
  out.r = rNear ? profile(0, est.rPx, sdR) : std::array<double, 2>{est.rPx - kZ95 * sdR, est.rPx + kZ95 * sdR};
  out.l = lNear ? profile(1, est.lPx, sdL) : std::array<double, 2>{est.lPx - kZ95 * sdL, est.lPx + kZ95 * sdL};
  if (out.l[0] > 0 && est.covValid)
    out.theta = std::array<double, 2>{est.thetaRad - kZ95 * sdT, est.thetaRad + kZ95 * sdT};
  out.valid = true;
  return out;
}

// The camera model's uncertainty at the fit (psf_fit.h, ModelPerturbation):
// for each parameter moved by its sigma, the change of the joint cost's
// gradient at the fit's point (the same profiles and edges, the shifted
// model's extra Gaussian, r scales or values), and from it the shift of the
// minimum, -H^-1 dg (H the Gauss-Newton normal equations there, the edges
// eliminated profile by profile as in the covariance), mapped to (r, l, theta).
// psf.cov gets the sum of their outer products (the sigmas independent: the
// model file keeps no covariance). `at`: the fit's point at +r.
void carryModelUncertainty(const std::vector<EdgeProfile>& profiles, const std::vector<size_t>& used,
                           const std::vector<ExactProfileCost>& costs, double gaussianSigmaPx, const FitPoint& at,
                           const std::vector<ModelPerturbation>& model, PsfEstimate& est) {
  const size_t m = used.size();
  if (at.normal.size() != m) return;
  const double* p = at.psf.data();
  const double l = std::hypot(p[1], p[2]);
  if (!(l > 1e-6)) return;
  // The PSF block's Schur complement and each profile's edge block, once.
  std::vector<Eigen::LDLT<Eigen::Matrix3d>> ee(m);
  Eigen::Matrix3d schur = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < m; ++k) {
    ee[k].compute(at.normal[k].ee);
    schur += at.normal[k].pp - at.normal[k].pe * ee[k].solve(at.normal[k].pe.transpose());
  }
  const Eigen::LDLT<Eigen::Matrix3d> schurLdlt(schur);
  if (schurLdlt.info() != Eigen::Success) return;
  // (r, mx, my) -> (r, l, theta)
  Eigen::Matrix3d jac;
  jac << 1, 0, 0, 0, p[1] / l, p[2] / l, 0, -p[2] / (l * l), p[1] / (l * l);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  est.modelEffects.clear();
  for (const ModelPerturbation& pert : model) {
    const bool newGauss = std::isfinite(pert.gaussianSigmaPx) && pert.gaussianSigmaPx != gaussianSigmaPx;
    const bool newScale = !pert.rScale.empty();
    const bool newValues = !pert.valueShift.empty();
    if (!newGauss && !newScale && !newValues) {
      est.modelEffects.push_back({pert.name, pert.sigma, {0, 0, 0}});
      continue;
    }
    const GaussianNodes gauss = gaussianNodes(newGauss ? pert.gaussianSigmaPx : gaussianSigmaPx);
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    ExactProfileCost::Normal n;
    for (size_t k = 0; k < m; ++k) {
      const size_t j = used[k];
      const double scale = newScale && j < pert.rScale.size() ? pert.rScale[j] : costs[k].rScale();
      const bool shifted = newValues && j < pert.valueShift.size() && pert.valueShift[j].size() == profiles[j].value.size();
      double c = 0;
      if (shifted) {
        EdgeProfile moved;
        moved.normalRad = profiles[j].normalRad;
        moved.curvature = profiles[j].curvature;
        moved.s = profiles[j].s;
        moved.value = profiles[j].value;
        for (size_t i = 0; i < moved.value.size(); ++i) moved.value[i] += pert.valueShift[j][i];
        const ExactProfileCost cost(moved, &gauss, scale);
        c = cost.normalEquations(p, at.edge[j].data(), n);
      } else {
        const ExactProfileCost cost(profiles[j], &gauss, scale);
        c = cost.normalEquations(p, at.edge[j].data(), n);
      }
      if (!std::isfinite(c)) return;
      const Eigen::Vector3d dgp = n.gp - at.normal[k].gp, dge = n.ge - at.normal[k].ge;
      b += dgp - at.normal[k].pe * ee[k].solve(dge);
    }
    const Eigen::Vector3d dPsf = -schurLdlt.solve(b);
    const Eigen::Vector3d d = jac * dPsf;
    if (!d.allFinite()) return;
    cov += d * d.transpose();
    est.modelEffects.push_back({pert.name, pert.sigma, {d(0), d(1), d(2)}});
  }
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) est.covModel[a][c] = cov(a, c), est.cov[a][c] += cov(a, c);
  est.modelCarried = true;
}

// The intervals widened by the model's sd (psf_fit.h): each end moved out so
// that its distance from the estimate is the root of the sum of its squared
// distance and (1.96 sd_model)^2; for a profiled end, in r^2 (l^2), where the
// edge widths move linearly with a change of the model (an extra Gaussian
// trades its variance against r^2 / 4), with sd_model of r^2 = 2 r sd_model.
void widenForModel(PsfEstimate& est) {
  PsfInterval95& iv = est.interval95;
  if (!iv.valid) return;
  auto widen = [](std::array<double, 2>& range, double x, double sdModel, bool squared) {
    if (!(sdModel > 0) || !std::isfinite(sdModel)) return;
    if (!squared) {
      const double dm = 1.96 * sdModel;
      range[0] = std::max(0.0, x - std::hypot(x - range[0], dm));
      range[1] = x + std::hypot(range[1] - x, dm);
      return;
    }
    const double w = x * x, dw = 1.96 * 2.0 * x * sdModel;
    const double lo = w - std::hypot(w - range[0] * range[0], dw), hi = w + std::hypot(range[1] * range[1] - w, dw);
    range[0] = lo > 0 ? std::sqrt(lo) : 0.0;
    range[1] = std::sqrt(hi);
  };
  widen(iv.r, est.rPx, std::sqrt(std::max(0.0, est.covModel[0][0])), iv.rProfiled);
  widen(iv.l, est.lPx, std::sqrt(std::max(0.0, est.covModel[1][1])), iv.lProfiled);
  if (iv.theta) {
    if (iv.l[0] <= 0) {
      iv.theta.reset();  // l's interval now reaches 0: theta undetermined
    } else {
      const double sd = std::sqrt(std::max(0.0, est.cov[2][2]));
      iv.theta = std::array<double, 2>{est.thetaRad - 1.96 * sd, est.thetaRad + 1.96 * sd};
    }
  }
}

}  // namespace

PsfFitResult fitExactPsf(const std::vector<EdgeProfile>& profiles, const std::vector<PaperEdgeFit>& start,
                         double gaussianSigmaPx, bool intervals, const std::function<bool(const PsfEstimate&)>& keep,
                         const std::vector<double>& rScale,
                         const std::function<std::vector<ModelPerturbation>()>& model) {
  PsfFitResult out;
  const GaussianNodes gauss = gaussianNodes(gaussianSigmaPx);
  std::vector<size_t> used;
  for (size_t j = 0; j < start.size(); ++j)
    if (start[j].ok) used.push_back(j);
  if (used.size() < 6) {
    out.message = "fewer than 6 edge profiles could be fitted";
    return out;
  }
  const MomentStart ms = momentStart(profiles, start, used);
  const double rStart = ms.r, lStart = ms.l, thetaStart = ms.theta;
  double psf[3] = {rStart, lStart * std::cos(thetaStart), lStart * std::sin(thetaStart)};
  std::vector<std::array<double, 3>> edge(profiles.size());
  std::vector<ExactProfileCost> costs;
  costs.reserve(used.size());
  for (size_t j : used) {
    edge[j] = {start[j].offsetPx, start[j].iMin, start[j].iMax};
    costs.emplace_back(profiles[j], &gauss, j < rScale.size() ? rScale[j] : 1.0);
  }
  // Levenberg-Marquardt over the PSF and every profile's edge (3 + 3 per
  // profile), each step from the Schur complement on the PSF block (the edges
  // eliminated profile by profile). Ceres's DENSE_SCHUR LM did the same, and
  // with its general machinery stage B took a fifth longer. Damping on the
  // diagonal of J'J; at most 60 iterations, as it had; it stops at a gain of
  // 1e-3 of chi-square (stopGain, below) where Ceres's function tolerance of
  // 1e-10 of the cost took a third more evaluations for changes of at most
  // 0.02 sd.
  const size_t m = used.size();
  std::vector<ProfileNormal> normal(m), trialNormal(m);
  auto totalCost = [&](const double* p, const std::vector<std::array<double, 3>>& e, std::vector<ProfileNormal>& out) {
    double c = 0;
    for (size_t k = 0; k < m; ++k) c += costs[k].normalEquations(p, e[used[k]].data(), out[k]);
    return c;
  };
  const double initialCost = totalCost(psf, edge, normal);
  double cost = initialCost;
  int iterations = 0, evaluations = 1;
  std::vector<Eigen::Matrix3d> eeInv(m);
  std::vector<std::array<double, 3>> trialEdge = edge;
  // The steps are taken in q = (+-r, t, theta) (motionFromT); T = d psf / d q.
  Eigen::Vector3d q(psf[0], std::max(kTFloor, lStart * lStart), thetaStart);
  auto psfOf = [&](const Eigen::Vector3d& at, double* p, Eigen::Matrix3d& t) {
    t << 1, 0, 0, 0, 0, 0, 0, 0, 0;
    p[0] = at(0);
    motionFromT(at(1), at(2), p + 1, t, 1, 1);
  };
  Eigen::Matrix3d tq;
  psfOf(q, psf, tq);
  // A step is worth taking while it gains more than a thousandth of a unit of
  // chi-square (the cost over sigma^2 / 2, sigma^2 from the cost itself), as in
  // the intervals' fits: the estimates then sit within a few hundredths of a
  // standard deviation of the minimum, and its cost within 1e-3 of chi-square.
  size_t samples = 0;
  for (size_t j : used) samples += profiles[j].s.size();
  const double dofFit = std::max(1.0, static_cast<double>(samples) - 3.0 - 3.0 * static_cast<double>(m));
  auto stopGain = [&](double c) { return std::max(1e-10 * c, 1e-3 * (c / dofFit)); };
  NielsenDamping damping;
  for (; iterations < 60 && std::isfinite(cost); ++iterations) {
    const double lambda = damping.lambda;
    Eigen::Matrix3d pp = Eigen::Matrix3d::Zero();
    for (const auto& nk : normal) pp += nk.pp;
    pp = tq.transpose() * pp * tq;
    Eigen::Matrix3d schur = pp;
    for (int a = 0; a < 3; ++a) schur(a, a) += lambda * std::clamp(pp(a, a), 1e-6, 1e32);
    Eigen::Vector3d b = Eigen::Vector3d::Zero(), gq = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < m; ++k) {
      Eigen::Matrix3d ee = normal[k].ee;
      for (int a = 0; a < 3; ++a) ee(a, a) += lambda * std::clamp(normal[k].ee(a, a), 1e-6, 1e32);
      eeInv[k] = ee.inverse();
      const Eigen::Matrix3d qe = tq.transpose() * normal[k].pe;
      schur -= qe * eeInv[k] * qe.transpose();
      gq += tq.transpose() * normal[k].gp;
      b += tq.transpose() * normal[k].gp - qe * eeInv[k] * normal[k].ge;
    }
    Eigen::Vector3d dq = -schur.ldlt().solve(b);
    if (!dq.allFinite()) break;
    if (q(1) + dq(1) < kTFloor) {
      // At the bound and pushed past it: l stays at its floor, and theta, which
      // the cost hardly knows there, where it is.
      // The step is then r's alone: the system solved with t and theta held.
      if (q(1) <= kTFloor) dq = Eigen::Vector3d(-b(0) / schur(0, 0), 0, 0);
      else dq *= (kTFloor - q(1)) / dq(1);
    }
    // theta at most 0.3 rad a step: where l is small the curvature in theta is
    // near zero and the undamped step went tens of radians to be refused.
    if (std::abs(dq(2)) > 0.3) dq *= 0.3 / std::abs(dq(2));
    const Eigen::Vector3d trialQ = q + dq;
    double trialPsf[3];
    Eigen::Matrix3d trialT;
    psfOf(trialQ, trialPsf, trialT);
    const Eigen::Vector3d dp(trialPsf[0] - psf[0], trialPsf[1] - psf[1], trialPsf[2] - psf[2]);
    double stepNorm2 = dp.squaredNorm();
    // The Gauss-Newton model's decrease for the whole step h = (dq, de):
    // -(g'h + h'J'Jh / 2), J'J's blocks as they are (the step may be cut short above).
    double predicted = -(gq.dot(dq) + 0.5 * dq.dot(pp * dq));
    for (size_t k = 0; k < m; ++k) {
      const Eigen::Vector3d qeDq = normal[k].pe.transpose() * tq * dq;
      const Eigen::Vector3d de = -eeInv[k] * (normal[k].ge + qeDq);
      for (int a = 0; a < 3; ++a) trialEdge[used[k]][a] = edge[used[k]][a] + de(a);
      stepNorm2 += de.squaredNorm();
      predicted -= normal[k].ge.dot(de) + qeDq.dot(de) + 0.5 * de.dot(normal[k].ee * de);
    }
    // Converged: the step would gain at most what the test below asks of a
    // taken one (with the damping small, the Gauss-Newton model's own
    // prediction), so it is not evaluated.
    if (predicted <= stopGain(cost) && lambda <= 1e-2) break;
    // The trial point with its normal equations: a step from a start this
    // close is nearly always taken, and then they are the next step's.
    const double trialCost = totalCost(trialPsf, trialEdge, trialNormal);
    ++evaluations;
    if (std::isfinite(trialCost) && trialCost < cost) {
      const double drop = cost - trialCost;
      std::copy(trialPsf, trialPsf + 3, psf);
      q = trialQ;
      tq = trialT;
      edge = trialEdge;
      cost = trialCost;
      normal.swap(trialNormal);
      damping.taken(drop, predicted);
      if (drop <= stopGain(cost) || stepNorm2 < 1e-20) {
        ++iterations;
        break;
      }
    } else if (!damping.refused()) {
      break;
    }
  }
  BM_LOG(Estimation, Debug) << "joint edge fit (" << m << " profiles): " << iterations << " iterations, " << evaluations
                            << " evaluations, cost " << initialCost << " -> " << cost;
  if (!std::isfinite(cost) || !std::isfinite(psf[0]) || !std::isfinite(psf[1]) || !std::isfinite(psf[2])) {
    out.message = "the joint edge fit returned non-finite values";
    return out;
  }
  const double l = std::hypot(psf[1], psf[2]);
  out.ok = true;
  const bool rFlipped = psf[0] < 0;
  psf[0] = std::abs(psf[0]);  // the same model (see ExactProfileCost)
  out.psf.rPx = psf[0];
  out.psf.lPx = l;
  out.psf.thetaRad = wrapTheta(std::atan2(psf[2], psf[1]));

  size_t pixels = 0;
  for (size_t j : used) pixels += profiles[j].s.size();
  const double dof = std::max(1.0, static_cast<double>(pixels) - 3.0 - 3.0 * used.size());
  const double sigma2 = 2.0 * cost / dof;
  out.rmsLevels = std::sqrt(2.0 * cost / std::max<size_t>(1, pixels));
  {
    // The PSF block's marginal covariance: the inverse of the Schur complement of
    // the normal equations, S = sum_k (Jp'Jp - Jp'Je (Je'Je)^-1 Je'Jp) over the
    // profiles k (Jp: d residual / d psf, Je: d residual / d edge_k). This equals
    // ceres::Covariance's PSF block without building the dense 195 x 195 problem.
    // From the normal equations at the fit's last point (at -r when it ended
    // there: r's row and column change sign).
    Eigen::Matrix3d schur = Eigen::Matrix3d::Zero();
    for (const auto& nk : normal) schur += nk.pp - nk.pe * nk.ee.ldlt().solve(nk.pe.transpose());
    if (rFlipped) schur.row(0) *= -1.0, schur.col(0) *= -1.0;
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(schur);
    const auto sv = svd.singularValues();
    if (l > 1e-6 && sv(2) > 1e-12 * sv(0) && std::isfinite(sv(0))) {
      const Eigen::Matrix3d c = schur.inverse();
      // (r, mx, my) -> (r, l, theta)
      Eigen::Matrix3d jac;
      jac << 1, 0, 0, 0, psf[1] / l, psf[2] / l, 0, -psf[2] / (l * l), psf[1] / (l * l);
      const Eigen::Matrix3d out3 = jac * c * jac.transpose() * sigma2;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) out.psf.cov[a][b] = out3(a, b);
      out.psf.covValid = true;
    }
  }
  const bool kept = !keep || keep(out.psf);
  const bool carryModel = model && kept && out.psf.covValid;
  if ((intervals && kept) || carryModel) {
    // The fit's point with its normal equations, at +r where it ended at -r
    // (r's row and column of J'J, and its gradient, change sign).
    FitPoint at{edge, normal, {psf[0], psf[1], psf[2]}, cost};
    if (rFlipped)
      for (auto& n : at.normal) n.pp.row(0) *= -1.0, n.pp.col(0) *= -1.0, n.pe.row(0) *= -1.0, n.gp(0) *= -1.0;
    // The intervals from the fit's own covariance and likelihood, then widened
    // by the model's share (added to the covariance after them).
    if (intervals && kept) out.psf.interval95 = exactIntervals(costs, used, at, sigma2, out.psf);
    if (carryModel) {
      carryModelUncertainty(profiles, used, costs, gaussianSigmaPx, at, model(), out.psf);
      if (out.psf.modelCarried) widenForModel(out.psf);
    }
  }
  // Each profile's residual RMS from its share of the cost at the fit's last
  // point (the normal equations there hold it).
  for (size_t k = 0; k < m; ++k) {
    const EdgeProfile& p = profiles[used[k]];
    EdgeReport e;
    e.normalRad = p.normalRad;
    PsfEstimate here = out.psf;
    here.rPx *= costs[k].rScale();
    e.widthPx = exactSupportPx(here, p.normalRad);
    e.offsetPx = edge[used[k]][0];
    e.inkLevel = edge[used[k]][1];
    e.paperLevel = edge[used[k]][2];
    e.rms = std::sqrt(2.0 * normal[k].cost / static_cast<double>(std::max<size_t>(1, p.s.size())));
    out.edges.push_back(e);
  }
  return out;
}

}  // namespace blurmatch::estimation

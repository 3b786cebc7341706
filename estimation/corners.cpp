#include "estimation/corners.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include <Eigen/Dense>
#include <ceres/ceres.h>
#include <opencv2/calib3d.hpp>

#include "estimation/edge_model.h"
#include "estimation/esf_table.h"
#include "estimation/marker_geometry.h"
#include "marker/marker_spec.h"

namespace blurmatch::estimation {
namespace {

constexpr int kChunksPerSide = 8;

// Residuals of one stretch of a side.
// line[0] = psi (normal angle towards the bright side, rad), line[1] = rho (px),
// line[2] = d (px; paper family only, held constant for exact);
// levels[0] = dark, levels[1] = bright.
// The pixel's signed distance is s = n(psi) . (x - mid) - rho.
struct SideResidual {
  const EdgeProfile* chunk;
  cv::Point2d mid;
  bool paper;
  double r, a, b, c;  // exact: the PSF across this side, fixed
  template <typename T>
  bool operator()(const T* line, const T* levels, T* residual) const {
    using std::cos;
    using std::sin;
    const T nx = cos(line[0]), ny = sin(line[0]);
    for (size_t i = 0; i < chunk->value.size(); ++i) {
      const cv::Point2d& p = chunk->position[i];
      const T s = nx * (p.x - mid.x) + ny * (p.y - mid.y) - line[1];
      const T e = paper ? paperEdgeSpread(s, line[2]) : exactEdgeSpread(s, T(r), T(a), b, c);
      residual[i] = levels[0] + (levels[1] - levels[0]) * e - T(chunk->value[i]);
    }
    return true;
  }
};

// The exact family's side residuals with the analytic Jacobian (the PSF is
// fixed here, so only s depends on the line): the side's ESF tabulated once
// (esf_table.h) and read back for every pixel and iteration.
// Parameter blocks: line (psi, rho, d: d unused, its column zero) and levels (dark, bright).
class ExactSideCost : public ceres::CostFunction {
 public:
  ExactSideCost(const EdgeProfile& chunk, cv::Point2d mid, const EsfTable& esf)
      : chunk_(chunk), mid_(mid), esf_(esf) {
    set_num_residuals(static_cast<int>(chunk.value.size()));
    mutable_parameter_block_sizes()->push_back(3);
    mutable_parameter_block_sizes()->push_back(2);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* line = parameters[0];
    const double* levels = parameters[1];
    const double nx = std::cos(line[0]), ny = std::sin(line[0]);
    const double contrast = levels[1] - levels[0];
    for (size_t i = 0; i < chunk_.value.size(); ++i) {
      const double dx = chunk_.position[i].x - mid_.x, dy = chunk_.position[i].y - mid_.y;
      const double s = nx * dx + ny * dy - line[1];
      double e, dS;
      esf_.eval(s, e, dS);
      residuals[i] = levels[0] + contrast * e - chunk_.value[i];
      if (jacobians && jacobians[0]) {
        double* j = jacobians[0] + 3 * i;
        j[0] = contrast * dS * (-ny * dx + nx * dy);
        j[1] = -contrast * dS;
        j[2] = 0.0;
      }
      if (jacobians && jacobians[1]) {
        double* j = jacobians[1] + 2 * i;
        j[0] = 1.0 - e;
        j[1] = e;
      }
    }
    return true;
  }

 private:
  const EdgeProfile& chunk_;
  cv::Point2d mid_;
  const EsfTable& esf_;
};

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

CornerFit fitCorners(const cv::Mat& image, const Detection& det, const PsfEstimate& psf, PsfFamily family) {
  CornerFit out;
  try {
    const double supportMax = psf.rPx + psf.lPx + 0.71;
    const double flat = 3.0;
    std::array<SideLine, 4> lines;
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
      const double support = psf.rPx + psf.lPx * std::abs(std::cos(phi - psf.thetaRad)) + 0.71;
      const double scale = pixelsPerUnit(det.markerToImage, 0, 0);
      BandSpec spec;
      spec.originPx = mid;
      spec.normal = n;
      spec.sMinPx = -(support + flat);
      spec.sMaxPx = std::min(support + flat, (marker::kQuietHalfSide - marker::kBodyHalfSide) * scale - supportMax - 1.0);
      spec.lateralHalfWidthPx = 0.5 * cv::norm(b - a);
      spec.clearancePx = supportMax + 1.0;
      const Obstacles obstacles = sideObstacles(det.markerToImage, det.markerId, side);
      EdgeProfile band = collectBand(image, spec, obstacles);
      // Split along the side into stretches with their own levels.
      std::array<EdgeProfile, kChunksPerSide> chunks;
      const cv::Point2d t(-n.y, n.x);
      const double half = spec.lateralHalfWidthPx;
      for (size_t i = 0; i < band.value.size(); ++i) {
        const double q = (band.position[i] - mid).dot(t);
        int k = static_cast<int>((q + half) / (2 * half) * kChunksPerSide);
        k = std::clamp(k, 0, kChunksPerSide - 1);
        chunks[k].position.push_back(band.position[i]);
        chunks[k].value.push_back(band.value[i]);
        chunks[k].s.push_back(band.s[i]);
      }
      double line[3] = {phi, 0.0, std::max(0.5, support - 0.71)};
      const double aSide = psf.lPx * std::abs(std::cos(phi - psf.thetaRad));
      const double bSide = 0.5 * std::abs(std::cos(phi)), cSide = 0.5 * std::abs(std::sin(phi));
      // The line's normal stays within a few mrad of phi in the fit: the pixel
      // box's projection, and so the ESF, is that of phi.
      std::optional<EsfTable> esf;
      if (family == PsfFamily::kExact) esf.emplace(psf.rPx, aSide, bSide, cSide);
      std::array<std::array<double, 2>, kChunksPerSide> levels;
      ceres::Problem problem;
      std::vector<std::pair<const ceres::CostFunction*, double*>> blocks;  // owned by problem
      int usedChunks = 0;
      size_t pixels = 0;
      for (int k = 0; k < kChunksPerSide; ++k) {
        const EdgeProfile& ch = chunks[k];
        if (ch.value.size() < 12) continue;
        double sMin = 1e300, sMax = -1e300;
        for (double s : ch.s) {
          sMin = std::min(sMin, s);
          sMax = std::max(sMax, s);
        }
        if (sMin > -support || sMax < support) continue;  // the edge is not crossed cleanly
        levels[k] = {det.inkLevel, det.paperLevel};
        ceres::CostFunction* cost = nullptr;
        if (family == PsfFamily::kExact) {
          cost = new ExactSideCost(ch, mid, *esf);
        } else {
          auto* f = new SideResidual{&ch, mid, true, psf.rPx, aSide, bSide, cSide};
          cost = new ceres::AutoDiffCostFunction<SideResidual, ceres::DYNAMIC, 3, 2>(f, static_cast<int>(ch.value.size()));
        }
        problem.AddResidualBlock(cost, nullptr, line, levels[k].data());
        blocks.emplace_back(cost, levels[k].data());
        ++usedChunks;
        pixels += ch.value.size();
      }
      if (usedChunks < 2) {
        out.message = "side " + std::to_string(side) + " has too few clean pixels (blur too large for the clearances)";
        return out;
      }
      if (family == PsfFamily::kExact) {
        problem.SetManifold(line, new ceres::SubsetManifold(3, {2}));
      } else {
        problem.SetParameterLowerBound(line, 2, 0.05);
      }
      ceres::Solver::Options o;
      o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
      o.linear_solver_type = ceres::DENSE_SCHUR;
      // The line starts within about a pixel; a relative change of 1e-8 in the
      // parameters is 1e-6 px on the corners, far below their noise.
      o.max_num_iterations = 25;
      o.function_tolerance = 1e-9;
      o.parameter_tolerance = 1e-8;
      o.num_threads = 1;
      o.logging_type = ceres::SILENT;
      ceres::Solver::Summary summary;
      ceres::Solve(o, &problem, &summary);
      if (!std::isfinite(line[0]) || !std::isfinite(line[1]) || summary.termination_type == ceres::FAILURE) {
        out.message = "the line fit of side " + std::to_string(side) + " failed";
        return out;
      }
      SideLine& sl = lines[side];
      sl.psi = line[0];
      sl.rho = line[1];
      sl.mid = mid;
      sl.rms = std::sqrt(2.0 * summary.final_cost / std::max<size_t>(1, pixels));
      out.sideRms[side] = sl.rms;
      // The line's marginal covariance: the inverse of the Schur complement of the
      // normal equations, S = sum_k (Jl'Jl - Jl'Je (Je'Je)^-1 Je'Jl) over the
      // stretches k (Jl: d residual / d line, Je: d residual / d levels_k), which is
      // what ceres::Covariance gives for the line block, without the SVD of the
      // dense Jacobian of thousands of rows (most of this stage's time).
      {
        const int m = family == PsfFamily::kExact ? 2 : 3;  // exact: d is held
        Eigen::Matrix3d schur = Eigen::Matrix3d::Zero();
        for (const auto& [cost, lv] : blocks) {
          const int n = cost->num_residuals();
          std::vector<double> res(static_cast<size_t>(n)), jl(3 * static_cast<size_t>(n)), je(2 * static_cast<size_t>(n));
          const double* params[2] = {line, lv};
          double* jac[2] = {jl.data(), je.data()};
          if (!cost->Evaluate(params, res.data(), jac)) continue;
          Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> Jl(jl.data(), n, 3);
          Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>> Je(je.data(), n, 2);
          const Eigen::Matrix3d ll = Jl.transpose() * Jl;
          const Eigen::Matrix<double, 3, 2> le = Jl.transpose() * Je;
          const Eigen::Matrix2d ee = Je.transpose() * Je;
          schur += ll - le * ee.ldlt().solve(le.transpose());
        }
        const Eigen::MatrixXd sm = schur.topLeftCorner(m, m);
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(sm);
        const auto sv = svd.singularValues();
        if (sv(m - 1) > 1e-12 * sv(0) && std::isfinite(sv(0))) {
          const Eigen::MatrixXd c = sm.inverse();
          const double dof = std::max(1.0, static_cast<double>(pixels) - 3.0 - 2.0 * usedChunks);
          const double s2 = 2.0 * summary.final_cost / dof;
          sl.cov = cv::Matx22d(c(0, 0), c(0, 1), c(1, 0), c(1, 1)) * s2;
          sl.covValid = true;
        }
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

std::optional<Pose> solvePose(const CornerFit& corners, const CameraModel& camera, double markerSizeM) {
  try {
    const cv::Matx33d k(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
    const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(camera.distortion.data()));
    std::vector<cv::Point2d> image(corners.cornersPx.begin(), corners.cornersPx.end());
    std::vector<cv::Point2d> undistorted;
    cv::undistortPoints(image, undistorted, k, dist, cv::noArray(), k);
    std::vector<cv::Point3d> object;
    for (const auto& c : marker::cornersUnit()) object.emplace_back(c.x * markerSizeM, c.y * markerSizeM, 0.0);
    cv::Mat rvec, tvec;
    if (!cv::solvePnP(object, undistorted, k, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE_SQUARE)) return std::nullopt;
    cv::solvePnPRefineLM(object, undistorted, k, cv::noArray(), rvec, tvec);
    Pose pose;
    for (int i = 0; i < 3; ++i) {
      pose.rvec[i] = rvec.at<double>(i);
      pose.tvec[i] = tvec.at<double>(i);
      if (!std::isfinite(pose.rvec[i]) || !std::isfinite(pose.tvec[i])) return std::nullopt;
    }
    if (corners.covValid) {
      // Gauss-Markov: cov(pose) = (J^T C^-1 J)^-1, J the projection's Jacobian (8 x 6).
      std::vector<cv::Point2d> projected;
      cv::Mat jacobian;
      cv::projectPoints(object, rvec, tvec, k, cv::noArray(), projected, jacobian);
      cv::Mat j = jacobian.colRange(0, 6).clone();  // d(u, v) / d(rvec, tvec)
      cv::Mat c(corners.cov);
      cv::Mat cInv;
      if (cv::invert(c, cInv, cv::DECOMP_SVD) > 0) {
        cv::Mat info = j.t() * cInv * j;
        cv::Mat poseCov;
        if (cv::invert(info, poseCov, cv::DECOMP_SVD) > 0) {
          for (int a = 0; a < 6; ++a)
            for (int b = 0; b < 6; ++b) pose.cov(a, b) = poseCov.at<double>(a, b);
          pose.covValid = true;
        }
      }
    }
    return pose;
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
}

}  // namespace blurmatch::estimation

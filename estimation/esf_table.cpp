#include "estimation/esf_table.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "estimation/edge_model.h"

namespace blurmatch::estimation {

GaussianNodes gaussianNodes(double sigmaPx, int count) {
  GaussianNodes out;
  out.sigmaPx = sigmaPx > 0 ? sigmaPx : 0;
  if (!(sigmaPx > 0) || count < 1) return out;
  // Golub-Welsch: the nodes of the physicists' Hermite polynomials are the
  // eigenvalues of the Jacobi matrix with off-diagonal sqrt(k / 2); the weights
  // (normalised to 1) are the squared first components of its eigenvectors.
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(count, count);
  for (int k = 1; k < count; ++k) jac(k, k - 1) = jac(k - 1, k) = std::sqrt(0.5 * k);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(jac);
  for (int k = 0; k < count; ++k) {
    const double w = eig.eigenvectors()(0, k) * eig.eigenvectors()(0, k);
    if (w < 1e-12) continue;
    out.offsetPx.push_back(sigmaPx * std::sqrt(2.0) * eig.eigenvalues()(k));
    out.weight.push_back(w);
  }
  double sum = 0;
  for (double w : out.weight) sum += w;
  for (double& w : out.weight) w /= sum;
  return out;
}

EsfTable::EsfTable(double r, double a, double b, double c, double stepPx, double gaussianSigmaPx) {
  const GaussianNodes gauss = gaussianNodes(gaussianSigmaPx);
  hi_ = r + a + (b + c) + gauss.reachPx();
  lo_ = -hi_;
  const size_t n = std::max<size_t>(2, static_cast<size_t>(std::ceil((hi_ - lo_) / stepPx)) + 1);
  step_ = n > 1 ? (hi_ - lo_) / static_cast<double>(n - 1) : 1.0;
  if (!(step_ > 0)) {  // a point PSF: a step edge
    hi_ = lo_ = 0;
    step_ = 1.0;
  }
  invStep_ = 1.0 / step_;
  lastNode_ = static_cast<double>(n - 1), lastInterval_ = n - 2;
  value_.resize(n);
  slope_.resize(n);
  // The PSF is point-symmetric (disk, segment, pixel box and Gaussian all
  // are), so E(-s) = 1 - E(s) and E'(-s) = E'(s): the nodes are symmetric
  // about 0 (lo = -hi), and the lower half is the upper half mirrored.
  // The boxes' corners once for every node.
  const EsfBoxes boxes(a, b, c);
  for (size_t i = n / 2; i < n; ++i) {
    const EdgeSpreadGradient g = blurredEdgeSpreadBoxes(lo_ + step_ * static_cast<double>(i), r, boxes, &gauss);
    value_[i] = g.value;
    slope_[i] = g.dS;
  }
  for (size_t i = 0; i < n / 2; ++i) {
    value_[i] = 1.0 - value_[n - 1 - i];
    slope_[i] = slope_[n - 1 - i];
  }
}

}  // namespace blurmatch::estimation

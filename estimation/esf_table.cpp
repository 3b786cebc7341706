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

namespace {
// The k-th antiderivative (k = -2 .. 3) of the CDF of a Gaussian of sigma at x
// (k = -1: the density, -2 its slope), each vanishing at -infinity, from Phi
// and phi at z = x / sigma.
double gaussianCdfAntiderivative(int k, double x, double sigma, double cdf, double pdf) {
  const double z = x / sigma, s2 = sigma * sigma;
  switch (k) {
    case -2: return -z * pdf / s2;
    case -1: return pdf / sigma;
    case 0: return cdf;
    case 1: return x * cdf + sigma * pdf;
    case 2: return 0.5 * ((x * x + s2) * cdf + x * sigma * pdf);
    default: return ((x * x * x + 3.0 * x * s2) * cdf + (x * x + 2.0 * s2) * sigma * pdf) / 6.0;
  }
}
}  // namespace

GaussianBoxTable::GaussianBoxTable(double b, double c, double sigmaPx) {
  if (!(sigmaPx > 0)) return;
  sigma_ = sigmaPx;
  double w[2] = {0, 0};
  int n = 0;
  if (b > kMinBoxHalfWidthPx) w[n++] = b;
  if (c > kMinBoxHalfWidthPx) w[n++] = c;
  // Beyond 7.5 sigma of the boxes the Gaussian's tail is below 1e-13: P1 is
  // x or 0 there, P0 1 or 0. A step of sigma / 8: the quintic's error is
  // about (1/8)^6 / 46080 of P1's sixth derivative, under 1e-10.
  hi_ = w[0] + w[1] + 7.5 * sigmaPx;
  lo_ = -hi_;
  const size_t nodes = static_cast<size_t>(std::ceil((hi_ - lo_) / (sigmaPx / 8.0))) + 1;
  step_ = (hi_ - lo_) / static_cast<double>(nodes - 1);
  invStep_ = 1.0 / step_;
  lastNode_ = static_cast<double>(nodes - 1), lastInterval_ = nodes - 2;
  node_.assign(4 * nodes, 0.0);
  double denom = 1;
  for (int i = 0; i < n; ++i) denom *= 2 * w[i];
  const double invRoot2 = 1.0 / std::sqrt(2.0), invRoot2Pi = 1.0 / std::sqrt(2.0 * std::numbers::pi);
  // The upper half from the closed forms (the box corners' signed sums), the
  // lower half mirrored: P0(-x) = 1 - P0(x), P1(-x) = P1(x) - x, P0' even,
  // P0'' odd (the bracket's PSF is symmetric; the nodes are symmetric about 0).
  for (size_t j = nodes / 2; j < nodes; ++j) {
    const double x = lo_ + step_ * static_cast<double>(j);
    double sums[4] = {0, 0, 0, 0};
    for (int mask = 0; mask < (1 << n); ++mask) {
      double xc = x, sign = 1;
      for (int i = 0; i < n; ++i) {
        if ((mask >> i) & 1) xc -= w[i], sign = -sign;
        else xc += w[i];
      }
      const double z = xc / sigmaPx;
      const double cdf = 0.5 * std::erfc(-z * invRoot2), pdf = invRoot2Pi * std::exp(-0.5 * z * z);
      for (int q = 0; q < 4; ++q) sums[q] += sign * gaussianCdfAntiderivative(n + 1 - q, xc, sigmaPx, cdf, pdf);
    }
    for (int q = 0; q < 4; ++q) node_[4 * j + q] = sums[q] / denom;
  }
  for (size_t j = 0; j < nodes / 2; ++j) {
    const size_t m = nodes - 1 - j;
    const double xm = lo_ + step_ * static_cast<double>(m);
    node_[4 * j + 0] = node_[4 * m + 0] - xm;
    node_[4 * j + 1] = 1.0 - node_[4 * m + 1];
    node_[4 * j + 2] = node_[4 * m + 2];
    node_[4 * j + 3] = -node_[4 * m + 3];
  }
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
  const int chebyshev = gauss.offsetPx.empty() ? 0 : chebyshevNodesFor(r, gauss.sigmaPx);
  if (chebyshev > 0 && chebyshev <= kMaxChebyshevNodes) {
    // Under the extra Gaussian, by its table (edge_model.h, GaussianBoxTable).
    const GaussianBoxTable table(b, c, gauss.sigmaPx);
    const size_t half = n - n / 2;
    std::vector<double> at(half), dR(half), dA(half);
    for (size_t i = 0; i < half; ++i) at[i] = lo_ + step_ * static_cast<double>(n / 2 + i);
    gaussianBoxSpreadBlock(at.data(), half, 0.0, r, a, table, chebyshev, value_.data() + n / 2, slope_.data() + n / 2,
                           dR.data(), dA.data());
  } else {
    for (size_t i = n / 2; i < n; ++i) {
      const EdgeSpreadGradient g = blurredEdgeSpreadBoxes(lo_ + step_ * static_cast<double>(i), r, boxes, &gauss);
      value_[i] = g.value;
      slope_[i] = g.dS;
    }
  }
  for (size_t i = 0; i < n / 2; ++i) {
    value_[i] = 1.0 - value_[n - 1 - i];
    slope_[i] = slope_[n - 1 - i];
  }
}

}  // namespace blurmatch::estimation

// The exact family's edge spread function for one fixed PSF across one edge
// direction, tabulated: where the PSF is held (the corner fits of stage C fit
// only the line and the levels), E(s) and dE/ds are sampled once on a fine
// grid and read back by cubic Hermite interpolation (value and slope exact at
// the nodes). One closed-form evaluation costs 16 asin/sqrt pairs; a lookup
// costs a few multiplies. At the default step the interpolation error is
// below 1e-6 of the contrast for the test's 60 random PSFs, and 4.4e-6 at
// worst over 400 (a sharp edge along the pixel grid); at stepFor's step, the
// same (tests/unit/test_estimation_edge_model.cpp).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace blurmatch::estimation {

class EsfTable {
 public:
  // The ESF of edge_model.h's exactEdgeSpreadGradient(s, r, a, b, c), blurred
  // by a Gaussian of gaussianSigmaPx where it is > 0.
  EsfTable(double r, double a, double b, double c, double stepPx = 1.0 / 64.0, double gaussianSigmaPx = 0.0);

  // A step for the PSF (r, a, b, c): the default, or a 128th of the support
  // r + a + b + c where that is longer. The error of the cubic interpolation
  // falls with the blur's width to the fourth power: with supports over
  // 2.5 px it is at most 1.3e-7 at this step (7e-9 at the default), under
  // the sharp edges' 4.4e-6, with a third of the nodes or fewer.
  static double stepFor(double r, double a, double b, double c) {
    const double support = r + a + (b + c);
    return support / 128.0 > 1.0 / 64.0 ? support / 128.0 : 1.0 / 64.0;
  }

  // E (0 dark .. 1 bright) and dE/ds at signed distance s (px). Without
  // branches (the node index clamped, the ends selected): no branch to
  // mispredict where pixels cross the support's ends. A NaN s reads node 0
  // and gives NaN.
  void eval(double s, double& value, double& slope) const {
    // (comparisons, not std::fmin/fmax: GCC calls libm's for those, a
    // third of the side fits' time; a NaN s gives x = 0)
    const double u = (s - lo_) * invStep_, above0 = u > 0.0 ? u : 0.0;
    const double x = above0 < lastNode_ ? above0 : lastNode_;
    const std::size_t k = static_cast<std::size_t>(x), i = k < lastInterval_ ? k : lastInterval_;
    const double t = x - static_cast<double>(i);
    const double t2 = t * t, t3 = t2 * t;
    const double v0 = value_[i], v1 = value_[i + 1];
    const double m0 = slope_[i] * step_, m1 = slope_[i + 1] * step_;
    const double v = (2 * t3 - 3 * t2 + 1) * v0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * v1 + (t3 - t2) * m1;
    const double d = ((6 * t2 - 6 * t) * v0 + (3 * t2 - 4 * t + 1) * m0 + (-6 * t2 + 6 * t) * v1 + (3 * t2 - 2 * t) * m1) *
                     invStep_;
    const bool below = s <= lo_, above = s >= hi_, nan = s != s;
    value = nan ? s : (below ? 0.0 : (above ? 1.0 : v));
    slope = nan ? s : (below || above ? 0.0 : d);
  }
  double supportPx() const { return hi_; }

 private:
  double lo_ = 0, hi_ = 0, step_ = 0, invStep_ = 0;
  double lastNode_ = 1;           // (the number of nodes less 1), x's largest value
  std::size_t lastInterval_ = 0;  // the last interval's first node: x = lastNode_ reads it at t = 1
  std::vector<double> value_, slope_;
};

}  // namespace blurmatch::estimation

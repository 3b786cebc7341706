#include "estimation/esf_table.h"

#include <algorithm>
#include <cmath>

#include "estimation/edge_model.h"

namespace blurmatch::estimation {

EsfTable::EsfTable(double r, double a, double b, double c, double stepPx) {
  hi_ = r + a + (b + c);
  lo_ = -hi_;
  const size_t n = std::max<size_t>(2, static_cast<size_t>(std::ceil((hi_ - lo_) / stepPx)) + 1);
  step_ = n > 1 ? (hi_ - lo_) / static_cast<double>(n - 1) : 1.0;
  if (!(step_ > 0)) {  // a point PSF: a step edge
    hi_ = lo_ = 0;
    step_ = 1.0;
  }
  invStep_ = 1.0 / step_;
  value_.resize(n);
  slope_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const EdgeSpreadGradient g = exactEdgeSpreadGradient(lo_ + step_ * static_cast<double>(i), r, a, b, c);
    value_[i] = g.value;
    slope_[i] = g.dS;
  }
}

}  // namespace blurmatch::estimation

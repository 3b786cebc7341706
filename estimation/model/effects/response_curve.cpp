// Effect `response_curve` (docs/effects.md): the camera's non-linear response, output = fs (x / fs)^(1 / gamma).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class ResponseCurve : public EffectBase<ResponseCurve> {
 public:
  std::string name() const override { return "response_curve"; }
  // A grid in ratios of sqrt(2) around linear (the fit takes the levels through
  // each, and fits from the two with the lowest chi2): gamma and the levels
  // are strongly coupled, and a fit from 1 alone crawls to a camera's 2.2.
  std::vector<std::vector<double>> starts(const StartContext&) const override {
    return {{1.0}, {0.5}, {0.7}, {1.4}, {2.0}, {2.8}, {4.0}};
  }
  // p[0] = gamma (> 0). Signals at or below 0 stay 0 (a tiny floor keeps pow differentiable).
  template <typename T>
  void responseT(const T* p, double fs, T& value) const {
    using std::pow;
    const T x = value < T(1e-6) ? T(1e-6) : value;
    value = T(fs) * pow(x / fs, T(1.0) / p[0]);
  }
};

BLURMATCH_REGISTER_EFFECT(ResponseCurve)

}  // namespace
}  // namespace blurmatch::estimation::model

// Effect `vignetting` (shared/specs/effects.md): light fall-off, gain 1 + k1 rho^2 + k2 rho^4, rho = distance from the principal point over half the image diagonal (cx, cy fixed at the principal point).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Vignetting : public EffectBase<Vignetting> {
 public:
  std::string name() const override { return "vignetting"; }
  std::string description() const override { return "gain 1 + k1 rho^2 + k2 rho^4 about the principal point"; }
  std::vector<ParamSpec> params() const override {
    return {{"k1", "", -1.0, 1.0, 0.0, 1e-5}, {"k2", "", -1.0, 1.0, 0.0, 1e-5}};
  }
  // p[0] = k1, p[1] = k2
  template <typename T>
  void gainT(const T* p, const PixelContext& c, T& value) const {
    const double half2 = 0.25 * (double(c.width) * c.width + double(c.height) * c.height);
    const double rho2 = ((c.u - c.cx) * (c.u - c.cx) + (c.v - c.cy) * (c.v - c.cy)) / half2;
    value = value * (T(1.0) + p[0] * rho2 + p[1] * (rho2 * rho2));
  }
};

BLURMATCH_REGISTER_EFFECT(Vignetting)

}  // namespace
}  // namespace blurmatch::estimation::model

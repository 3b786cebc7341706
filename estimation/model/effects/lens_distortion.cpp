// Effect `lens_distortion` (docs/effects.md): radial and tangential distortion not in the session's intrinsics: OpenCV's (k1, k2, p1, p2, k3), added to the intrinsics' coefficients.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class LensDistortion : public EffectBase<LensDistortion> {
 public:
  std::string name() const override { return "lens_distortion"; }
  // p[0..4] = k1, k2, p1, p2, k3 (added to the session's)
  template <typename T>
  void distortionT(const T* p, T* coeffs) const {
    for (int i = 0; i < 5; ++i) coeffs[i] = coeffs[i] + p[i];
  }
};

BLURMATCH_REGISTER_EFFECT(LensDistortion)

}  // namespace
}  // namespace blurmatch::estimation::model

// Effect `gaussian_blur` (docs/effects.md): an extra Gaussian of sigma_px convolved with the optical PSF (aberrations, diffraction, cross-talk).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class GaussianBlur : public EffectBase<GaussianBlur> {
 public:
  std::string name() const override { return "gaussian_blur"; }
  // p[0] = sigma_px (>= 0)
  template <typename T>
  void psfT(const T* p, const PsfContext<T>&, PsfState<T>& s) const {
    s.gaussVarPx2 = s.gaussVarPx2 + p[0] * p[0];
  }
};

BLURMATCH_REGISTER_EFFECT(GaussianBlur)

}  // namespace
}  // namespace blurmatch::estimation::model

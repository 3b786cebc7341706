// Effect `defocus` (docs/effects.md): the uniform disk (pillbox) PSF of radius r_px, per frame.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Defocus : public EffectBase<Defocus> {
 public:
  std::string name() const override { return "defocus"; }
  // p[0] = r_px (>= 0)
  template <typename T>
  void psfT(const T* p, const PsfContext<T>&, PsfState<T>& s) const {
    s.rPx = p[0];
  }
};

BLURMATCH_REGISTER_EFFECT(Defocus)

}  // namespace
}  // namespace blurmatch::estimation::model

// Effect `defocus` (shared/specs/effects.md): the uniform disk (pillbox) PSF of radius r_px, per frame.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Defocus : public EffectBase<Defocus> {
 public:
  std::string name() const override { return "defocus"; }
  std::string description() const override { return "uniform disk PSF of radius r_px (seed Eq. 2)"; }
  std::vector<ParamSpec> params() const override { return {{"r_px", "px", 0.0, 30.0, 0.0, 1e-4}}; }
  Scope scope() const override { return Scope::kFrame; }
  bool base() const override { return true; }
  // p[0] = r_px (>= 0)
  template <typename T>
  void psfT(const T* p, const PsfContext<T>&, PsfState<T>& s) const {
    s.rPx = p[0];
  }
};

BLURMATCH_REGISTER_EFFECT(Defocus)

}  // namespace
}  // namespace blurmatch::estimation::model

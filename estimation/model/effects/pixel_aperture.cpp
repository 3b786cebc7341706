// Effect `pixel_aperture` (docs/effects.md): the sensor integrates over the pixel's 1 x 1 px area (fill factor 1); no parameters.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class PixelAperture : public EffectBase<PixelAperture> {
 public:
  std::string name() const override { return "pixel_aperture"; }
  template <typename T>
  void psfT(const T*, const PsfContext<T>&, PsfState<T>& s) const {
    s.pixelAperture = true;
  }
};

BLURMATCH_REGISTER_EFFECT(PixelAperture)

}  // namespace
}  // namespace blurmatch::estimation::model

// Effect `motion` (docs/effects.md): uniform linear motion from -l to +l at theta, per frame; with --motion exposure, l = speed * exposure / 2 and theta the velocity's direction.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Motion : public EffectBase<Motion> {
 public:
  std::string name() const override { return "motion"; }
  bool frameParamsFromExposure() const override { return true; }
  // p[0] = l_px (>= 0), p[1] = theta_rad (image axes); unused under motionFromExposure.
  template <typename T>
  void psfT(const T* p, const PsfContext<T>& c, PsfState<T>& s) const {
    if (c.motionFromExposure) {
      s.lPx = T(c.speedPxPerUs * c.exposureUs * 0.5);
      s.thetaRad = T(c.velocityRad);
    } else {
      s.lPx = p[0];
      s.thetaRad = p[1];
    }
  }
};

BLURMATCH_REGISTER_EFFECT(Motion)

}  // namespace
}  // namespace blurmatch::estimation::model

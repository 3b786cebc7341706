// Effect `exposure_offset` (docs/effects.md): the effective exposure is the reported one plus offset_us: l = speed * (exposure + offset) / 2 (only with --motion exposure).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class ExposureOffset : public EffectBase<ExposureOffset> {
 public:
  std::string name() const override { return "exposure_offset"; }
  bool needsExposureMotion() const override { return true; }
  // p[0] = offset_us; adds speed * offset / 2 to l (after `motion`).
  template <typename T>
  void psfT(const T* p, const PsfContext<T>& c, PsfState<T>& s) const {
    if (!c.motionFromExposure) return;
    s.lPx = s.lPx + p[0] * (c.speedPxPerUs * 0.5);
    if (s.lPx < T(0)) s.lPx = T(0);
  }
};

BLURMATCH_REGISTER_EFFECT(ExposureOffset)

}  // namespace
}  // namespace blurmatch::estimation::model

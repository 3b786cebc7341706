// Effect `defocus_gradient` (docs/effects.md): the defocus radius varies with depth over a tilted marker (thin lens), r(w) = r_px |1/w_f - 1/w| / |1/w_f - 1/z_c|.
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class DefocusGradient : public EffectBase<DefocusGradient> {
 public:
  std::string name() const override { return "defocus_gradient"; }
  // Neutral: focus at infinity is not neutral in general, but a focus far from
  // the marker gives r(w) ~ r_px z_c / w, close to uniform; the exactly neutral
  // value is 0 (read as "off": the effect passes r through).
  // Focus nearer and farther than the marker give gradients of opposite sign: try both.
  std::vector<std::vector<double>> starts(const StartContext& c) const override {
    return {{0.5 * c.typicalDepthM}, {2.0 * c.typicalDepthM}};
  }
  // p[0] = focus_m (w_f); 0 means off.
  template <typename T>
  void psfT(const T* p, const PsfContext<T>& c, PsfState<T>& s) const {
    using std::abs;
    if (!(p[0] > T(1e-6))) return;
    const T num = abs(T(1.0) / p[0] - T(1.0) / c.depthM);
    const T den = abs(T(1.0) / p[0] - T(1.0) / c.centreDepthM);
    if (!(den > T(1e-9))) return;
    s.rPx = s.rPx * num / den;
  }
};

BLURMATCH_REGISTER_EFFECT(DefocusGradient)

}  // namespace
}  // namespace blurmatch::estimation::model

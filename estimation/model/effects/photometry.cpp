// Effect `photometry` (docs/effects.md): the ink's and the paper's linear levels per frame (DN); the noise is measured, not fitted (estimation/model/noise_model.h).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Photometry : public EffectBase<Photometry> {
 public:
  std::string name() const override { return "photometry"; }
  std::optional<std::array<int, 2>> linearLevels() const override { return std::array<int, 2>{0, 1}; }
  // p[0] = ink_dn, p[1] = paper_dn; value = ink + (paper - ink) * E.
  template <typename T>
  bool linearT(const T* p, const T& e, T& value) const {
    value = p[0] + (p[1] - p[0]) * e;
    return true;
  }
};

BLURMATCH_REGISTER_EFFECT(Photometry)

}  // namespace
}  // namespace blurmatch::estimation::model

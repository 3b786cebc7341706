// Effect `vignetting` (docs/effects.md): light fall-off, gain 1 + k1 rho^2 + k2 rho^4,
// rho = distance from the centre (cx, cy) over half the image diagonal. The
// centre is fitted, from starts over the frame (starts, below).
// Checklist for adding an effect: estimation/model/effect.h.
#include <cmath>
#include <vector>

#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {
namespace {

class Vignetting : public EffectBase<Vignetting> {
 public:
  std::string name() const override { return "vignetting"; }
  // Neutral gain at the principal point, and a mild fall-off centred at the
  // principal point and on a 3 x 3 grid over the frame: at k1 = k2 = 0 the
  // centre has no gradient, so a start there alone finds an off-centre
  // vignetting (a tilted lens, a lamp to one side) only by chance.
  std::vector<std::vector<double>> starts(const StartContext& c) const override {
    std::vector<std::vector<double>> out{{0.0, 0.0, c.cx, c.cy}, {-0.15, 0.0, c.cx, c.cy}};
    for (double fy : {1.0 / 6.0, 0.5, 5.0 / 6.0})
      for (double fx : {1.0 / 6.0, 0.5, 5.0 / 6.0})
        if (fx != 0.5 || fy != 0.5) out.push_back({-0.15, 0.0, fx * c.width, fy * c.height});
    return out;
  }
  // p[0] = k1, p[1] = k2, p[2] = cx (px), p[3] = cy (px)
  template <typename T>
  void gainT(const T* p, const PixelContext& c, T& value) const {
    const double half2 = 0.25 * (double(c.width) * c.width + double(c.height) * c.height);
    const T du = T(c.u) - p[2], dv = T(c.v) - p[3];
    const T rho2 = (du * du + dv * dv) / half2;
    value = value * (T(1.0) + p[0] * rho2 + p[1] * (rho2 * rho2));
  }
};

BLURMATCH_REGISTER_EFFECT(Vignetting)

}  // namespace
}  // namespace blurmatch::estimation::model

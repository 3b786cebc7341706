// defocus_gradient (docs/effects.md): the defocus radius follows each point's
// depth over a tilted marker (thin lens). The renderer builds one kernel per
// radius bin (renderer.cpp, defocusRadiusAtDepth); this effect gives it the
// focus distance w_f, from the scene or from a trajectory's lens.
#include <cmath>

#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class DefocusGradientSim : public SimEffect {
 public:
  std::string name() const override { return "defocus_gradient"; }
  // params: focus_m (NaN until the lens gives it).
  std::optional<ParamError> checkParams(const SimParams& p) const override {
    if (!std::isnan(p[0]) && !(p[0] > 0.0)) return ParamError{"focus_m", "must be > 0 (got 0)"};
    return std::nullopt;
  }
  std::optional<std::string> checkFrame(const SimParams& p, const SimFrameFacts& f) const override {
    if (f.rPx > 0.0 && !std::isnan(p[0]) && std::abs(1.0 / p[0] - 1.0 / f.centreDepthM) < 1e-9)
      return "effects.defocus_gradient.focus_m: equals the marker centre's depth while r_px > 0";
    return std::nullopt;
  }
  // focus_m 0 (its neutral value, which a scene cannot give): off.
  void psf(const SimParams& p, SimPsf& psf) const override {
    if (p[0] > 0.0) psf.defocusFocusM = p[0];
  }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::DefocusGradientSim;
BLURMATCH_REGISTER_SIM_EFFECT(DefocusGradientSim)

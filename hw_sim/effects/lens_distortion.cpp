// lens_distortion (docs/effects.md): radial and tangential distortion beyond
// the session's intrinsics. hw_sim renders through the camera whose OpenCV
// coefficients are the intrinsics' plus these (camera_model.h projects).
#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class LensDistortionSim : public SimEffect {
 public:
  std::string name() const override { return "lens_distortion"; }
  // params: k1, k2, p1, p2, k3 (OpenCV's order), added element-wise.
  void lens(const SimParams& p, std::array<double, 5>& distortion) const override {
    for (size_t i = 0; i < 5; ++i) distortion[i] += p[i];
  }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::LensDistortionSim;
BLURMATCH_REGISTER_SIM_EFFECT(LensDistortionSim)

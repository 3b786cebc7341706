// gaussian_blur (docs/effects.md): an extra Gaussian convolved with the optical
// PSF; psf_kernel.cpp samples it on the fine grid with the disk and the segment.
#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class GaussianBlurSim : public SimEffect {
 public:
  std::string name() const override { return "gaussian_blur"; }
  // params: sigma_px.
  void psf(const SimParams& p, SimPsf& psf) const override { psf.gaussianSigmaPx = p[0]; }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::GaussianBlurSim;
BLURMATCH_REGISTER_SIM_EFFECT(GaussianBlurSim)

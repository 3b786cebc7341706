// response_curve (docs/effects.md): the camera's non-linear response, on the
// read-out DN before rounding: output = fs (x / fs)^(1/gamma), x clamped to [0, fs].
#include <algorithm>
#include <cmath>

#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class ResponseCurveSim : public SimEffect {
 public:
  std::string name() const override { return "response_curve"; }
  // params: gamma.
  bool hasResponse() const override { return true; }
  double response(const SimParams& p, double dn, double fs) const override {
    return fs * std::pow(std::clamp(dn, 0.0, fs) / fs, 1.0 / p[0]);
  }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::ResponseCurveSim;
BLURMATCH_REGISTER_SIM_EFFECT(ResponseCurveSim)

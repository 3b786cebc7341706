// vignetting (docs/effects.md): light falls off towards the corners; the mean
// electrons at each pixel centre are multiplied by the gain
// 1 + k1 rho^2 + k2 rho^4, rho = distance from (cx, cy) over half the diagonal.
#include <cmath>

#include "config/validators.h"
#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class VignettingSim : public SimEffect {
 public:
  std::string name() const override { return "vignetting"; }
  // params: k1, k2, cx, cy (the centre resolved to the principal point before rendering).
  std::optional<std::string> checkFrame(const SimParams& p, const SimFrameFacts& f) const override {
    // The gain must stay positive over the frame itself (config/validators.h).
    const double halfDiag = 0.5 * std::hypot(static_cast<double>(f.width), static_cast<double>(f.height));
    if (auto bad = validators::gainField([&](double x, double y) { return gain(p, x, y, halfDiag); }, p[2], p[3],
                                         {{"k1", p[0]}, {"k2", p[1]}, {"cx", p[2]}, {"cy", p[3]}}, f.width, f.height))
      return bad->toString("effects.vignetting.");
    return std::nullopt;
  }
  bool hasGain() const override { return true; }
  double gain(const SimParams& p, double x, double y, double halfDiag) const override {
    const double rho2 = (std::pow(x - p[2], 2) + std::pow(y - p[3], 2)) / (halfDiag * halfDiag);
    return 1.0 + p[0] * rho2 + p[1] * rho2 * rho2;
  }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::VignettingSim;
BLURMATCH_REGISTER_SIM_EFFECT(VignettingSim)

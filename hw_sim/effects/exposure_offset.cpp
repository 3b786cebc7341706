// exposure_offset (docs/effects.md): the effective exposure differs from the
// reported one by a constant. The motion blur and the signal follow the
// effective exposure; frames.jsonl keeps the reported one.
#include <string>

#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class ExposureOffsetSim : public SimEffect {
 public:
  std::string name() const override { return "exposure_offset"; }
  // params: offset_us.
  std::optional<std::string> checkFrame(const SimParams& p, const SimFrameFacts& f) const override {
    if (!(f.exposureUs + p[0] > 0.0))
      return "exposure_us + exposure_offset.offset_us must be > 0 (got " + std::to_string(f.exposureUs + p[0]) + " us)";
    return std::nullopt;
  }
  double exposureUs(const SimParams& p, double reportedUs) const override { return reportedUs + p[0]; }
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::ExposureOffsetSim;
BLURMATCH_REGISTER_SIM_EFFECT(ExposureOffsetSim)

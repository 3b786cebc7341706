// sensor_crosstalk: hw_sim's own effect outside the vocabulary (docs/hw_sim.md,
// "The extra effect"): what the model cannot explain, for diagnose's tests. A
// fraction of each pixel's charge leaks to its right-hand neighbour.
#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {
namespace {

class SensorCrosstalkSim : public SimEffect {
 public:
  SensorCrosstalkSim() {
    spec_.name = "sensor_crosstalk";
    spec_.cause = "charge leaking to the right-hand neighbour pixel";
    spec_.does = "a fraction of each pixel's signal moves one pixel to the right";
    spec_.stage = vocab::Stage::kSensor;
    vocab::Param f;
    f.name = f.json = "fraction";
    f.lower = 0.0, f.upper = 0.5;
    f.meaning = "the fraction of each pixel's charge that moves right";
    spec_.params = {f};
  }
  std::string name() const override { return spec_.name; }
  const vocab::EffectSpec* spec() const override { return &spec_; }
  // params: fraction.
  bool hasCharge(const SimParams& p) const override { return p[0] > 0.0; }
  void charge(const SimParams& p, double* pixels, int w, int h, size_t stride) const override {
    const double f = p[0];
    for (int y = 0; y < h; ++y) {
      double* o = pixels + static_cast<size_t>(y) * stride;
      // The charge a pixel keeps, plus what its left neighbour leaks; the last
      // column's leak leaves the sensor, the first column gets its own level's
      // leak from the (unseen) column beyond, as if the scene continued.
      double prevLeak = o[0] * f;
      for (int x = 0; x < w; ++x) {
        const double leak = o[x] * f;
        o[x] = o[x] - leak + prevLeak;
        prevLeak = leak;
      }
    }
  }

 private:
  vocab::EffectSpec spec_;
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::SensorCrosstalkSim;
BLURMATCH_REGISTER_SIM_EFFECT(SensorCrosstalkSim)

// The out-of-tree toy effect of tests/integration/test_plugin_out_of_tree.cpp
// (docs/tutorial-add-an-effect.md, "Both sides"): charge leaking to the pixel
// below, an effect blurmatch knows nothing of. One file, two classes and their
// registration: the model side (fitted by diagnose, applied by estimate) and
// the simulator side (rendered by simulate), each with its own formula.
#include "estimation/model/plugin.h"
#include "hw_sim/effects/sim_effect.h"

using blurmatch::estimation::model::EffectBase;
using blurmatch::estimation::model::Tap;

// The model side: a fraction f of each pixel's signal comes from the pixel above.
class VerticalCrosstalk : public EffectBase<VerticalCrosstalk> {
 public:
  std::string name() const override { return "vertical_crosstalk"; }
  blurmatch::vocab::EffectSpec spec() const override {
    blurmatch::vocab::EffectSpec e;
    e.name = name();
    e.cause = "charge leaking to the pixel below";
    e.does = "charge leak to the lower neighbour, fraction f";
    e.scope = blurmatch::vocab::Scope::kSession;
    e.stage = blurmatch::vocab::Stage::kSensor;
    blurmatch::vocab::Param f;
    f.name = f.json = "fraction";
    f.lower = 0.0, f.upper = 0.5, f.neutral = 0.0, f.step = 1e-5, f.start = 0.05;
    f.meaning = "the fraction of each pixel's charge that moves down";
    e.params = {f};
    return e;
  }
  // out(u, v) = (1 - f) in(u, v) + f in(u, v - 1)
  template <typename T>
  bool tapsT(const T* p, std::vector<Tap<T>>& out) const {
    out.push_back({0, 0, T(1.0) - p[0]});
    out.push_back({0, -1, p[0]});
    return true;
  }
};

// The simulator side: hw_sim moves the charge itself, column by column, in
// electrons before the noise. Its parameters are the model side's description
// (the vocabulary's, once the plugin is loaded).
class VerticalCrosstalkSim : public blurmatch::hwsim::SimEffect {
 public:
  std::string name() const override { return "vertical_crosstalk"; }
  bool hasCharge(const blurmatch::hwsim::SimParams& p) const override { return p[0] > 0.0; }
  void charge(const blurmatch::hwsim::SimParams& p, double* pixels, int width, int height,
              size_t stride) const override {
    const double f = p[0];
    for (int x = 0; x < width; ++x) {
      // The top row receives its own level's leak, as if the scene continued above.
      double fromAbove = pixels[x] * f;
      for (int y = 0; y < height; ++y) {
        double& e = pixels[static_cast<size_t>(y) * stride + static_cast<size_t>(x)];
        const double leak = e * f;
        e += fromAbove - leak;
        fromAbove = leak;
      }
    }
  }
};

BLURMATCH_PLUGIN_EFFECT(VerticalCrosstalk)
BLURMATCH_PLUGIN_SIM_EFFECT(VerticalCrosstalkSim)

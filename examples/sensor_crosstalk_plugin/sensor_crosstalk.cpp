// A user's own effect, built outside blurmatch's source tree as a plugin
// (docs/tutorial-add-an-effect.md): hw_sim's sensor_crosstalk, which the
// vocabulary lacks. Build it against an installed blurmatch:
//
//   cmake --install build --prefix $HOME/blurmatch
//   cmake -S examples/sensor_crosstalk_plugin -B build-plugin -DCMAKE_PREFIX_PATH=$HOME/blurmatch
//   cmake --build build-plugin
//   blurmatch diagnose SESSION --plugin build-plugin/sensor_crosstalk.so --effects +sensor_crosstalk
//
// tests/integration/test_plugin_out_of_tree.cpp builds this folder so, and
// tests/integration/test_model_plugin.cpp compiles this file into its test.
#include "estimation/model/plugin.h"

using blurmatch::estimation::model::EffectBase;
using blurmatch::estimation::model::Tap;

// A fraction f of each pixel's charge moves to its right-hand neighbour.
class SensorCrosstalk : public EffectBase<SensorCrosstalk> {
 public:
  std::string name() const override { return "sensor_crosstalk"; }
  blurmatch::vocab::EffectSpec spec() const override {
    blurmatch::vocab::EffectSpec e;
    e.name = name();
    e.cause = "charge leaking to the right-hand neighbour pixel";
    e.does = "charge leak to the right neighbour, fraction f";
    e.scope = blurmatch::vocab::Scope::kSession;
    blurmatch::vocab::Param f;
    f.name = f.json = "fraction";
    f.lower = 0.0, f.upper = 0.5, f.neutral = 0.0, f.step = 1e-5, f.start = 0.05;
    e.params = {f};
    return e;
  }
  // out(u) = (1 - f) in(u) + f in(u - 1)
  template <typename T>
  bool tapsT(const T* p, std::vector<Tap<T>>& out) const {
    out.push_back({0, 0, T(1.0) - p[0]});
    out.push_back({-1, 0, p[0]});
    return true;
  }
};

BLURMATCH_PLUGIN_EFFECT(SensorCrosstalk)

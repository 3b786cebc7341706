// The simulator side of a user's plugin (BLURMATCH_PLUGIN_SIM_EFFECT in
// hw_sim/effects/sim_effect.h): `blurmatch simulate --plugin FILE.so`.
#pragma once

#include <string>

#include "config/status.h"

namespace blurmatch::hwsim {

// Registers the simulator side of a plugin that the model-side loader
// (estimation/model/plugin.h, loadEffectPlugin: the version checked before any
// of its code runs) has already loaded. Returns true when it has a simulator
// side and registered it, false when it has none (a model-side-only plugin:
// its effect can be fitted, not rendered). InvalidArgument naming the file when
// it is not loaded yet or its simulator effect is refused (a name taken, no
// description). Once per path.
Expected<bool> loadSimEffectPlugin(const std::string& path);

}  // namespace blurmatch::hwsim

#include "hw_sim/effects/plugin.h"

#include <dlfcn.h>

#include <cstdlib>
#include <map>
#include <mutex>

#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {

Expected<bool> loadSimEffectPlugin(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, bool> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  char* real = ::realpath(path.c_str(), nullptr);
  const std::string key = real ? real : path;
  std::free(real);
  if (auto it = loaded.find(key); it != loaded.end()) return it->second;
  // RTLD_NOLOAD: only a library the model-side loader checked and loaded; none
  // of an unchecked plugin's code runs here.
  void* handle = ::dlopen(key.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
  if (!handle)
    return invalidArgument(path + ": not loaded as a plugin yet (its version is checked by the model-side loader first)");
  using RegisterFn = bool (*)();
  auto registerFn = reinterpret_cast<RegisterFn>(::dlsym(handle, "blurmatch_plugin_register_sim"));
  if (!registerFn) {
    loaded[key] = false;
    return false;
  }
  const size_t before = SimEffectRegistry::instance().names().size();
  if (!registerFn() || SimEffectRegistry::instance().names().size() != before + 1)
    return invalidArgument(path + ": its simulator effect was not registered (a name hw_sim already renders, or no "
                                  "description: the plugin's model side must describe it, or its spec() must)");
  loaded[key] = true;
  return true;
}

}  // namespace blurmatch::hwsim

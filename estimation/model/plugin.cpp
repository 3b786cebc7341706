#include "estimation/model/plugin.h"

#include <dlfcn.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <mutex>
#include <set>

#include "config/files.h"

namespace blurmatch::estimation::model {

std::string pluginTag() { return BLURMATCH_VERSION "/effect-abi-" BLURMATCH_PLUGIN_ABI; }

namespace {

constexpr size_t kMaxPluginBytes = size_t(1) << 30;

// The tag a plugin carries as data (BLURMATCH_PLUGIN_EFFECT), read from its
// file: nothing of the plugin runs. nullopt when it has none.
std::optional<std::string> tagInFile(const std::string& bytes) {
  static const std::string prefix = BLURMATCH_PLUGIN_TAG_PREFIX;
  const size_t at = bytes.find(prefix);
  if (at == std::string::npos) return std::nullopt;
  const size_t from = at + prefix.size();
  size_t end = bytes.find('\0', from);
  if (end == std::string::npos || end - from > 256) end = std::min(bytes.size(), from + 256);
  return bytes.substr(from, end - from);
}

}  // namespace

Status loadEffectPlugin(const std::string& path) {
  static std::mutex mutex;
  static std::set<std::string> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return notFound(path + ": no such plugin file");
  if (!S_ISREG(st.st_mode)) return invalidArgument(path + ": not a regular file (a plugin is a shared library, .so)");
  char* real = ::realpath(path.c_str(), nullptr);
  const std::string key = real ? real : path;
  std::free(real);
  if (loaded.count(key)) return Status::ok();
  // The version first, from the file: dlopen() would run the plugin's
  // constructors, built against another blurmatch's classes.
  {
    auto bytes = readFile(key, kMaxPluginBytes);
    if (!bytes) return bytes.status();
    if (bytes->compare(0, 4, "\x7f" "ELF") != 0)
      return invalidArgument(path + ": cannot be loaded as a plugin: not a shared library (no ELF header; a plugin "
                                    "is built with find_package(blurmatch): docs/tutorial-add-an-effect.md)");
    const auto tag = tagInFile(*bytes);
    if (!tag)
      return invalidArgument(path + ": not a blurmatch plugin (no BLURMATCH_PLUGIN_EFFECT tag in it: "
                                    "estimation/model/plugin.h), or one built against a blurmatch older than " +
                             pluginTag() + ": rebuild it against this blurmatch");
    if (*tag != pluginTag())
      return invalidArgument(path + ": built against blurmatch " + *tag + ", this is blurmatch " + pluginTag() +
                             ": rebuild the plugin against this blurmatch (cmake --install, then its own build); "
                             "none of its code was run");
  }
  // RTLD_NOW: every symbol it needs from blurmatch is resolved here, so that a
  // plugin built against another blurmatch fails now, with dlopen's reason,
  // rather than in the middle of a fit. The executable exports its symbols.
  void* handle = ::dlopen(key.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* why = ::dlerror();
    return invalidArgument(path + ": cannot be loaded as a plugin: " + (why ? why : "unknown error") +
                           " (a plugin is built with find_package(blurmatch) against this blurmatch " +
                           pluginTag() + ": docs/tutorial-add-an-effect.md)");
  }
  using TagFn = const char* (*)();
  using RegisterFn = bool (*)();
  auto tagFn = reinterpret_cast<TagFn>(::dlsym(handle, "blurmatch_plugin_built_against"));
  auto registerFn = reinterpret_cast<RegisterFn>(::dlsym(handle, "blurmatch_plugin_register"));
  if (!tagFn || !registerFn) {
    ::dlclose(handle);
    return invalidArgument(path + ": not a blurmatch plugin (no BLURMATCH_PLUGIN_EFFECT in it: "
                                  "estimation/model/plugin.h)");
  }
  const std::string tag = tagFn() ? tagFn() : "";
  if (tag != pluginTag()) {
    ::dlclose(handle);
    return invalidArgument(path + ": built against blurmatch " + tag + ", this is blurmatch " + pluginTag() +
                           ": rebuild the plugin against this blurmatch (cmake --install, then its own build)");
  }
  const size_t before = EffectRegistry::instance().names().size();
  if (!registerFn() || EffectRegistry::instance().names().size() != before + 1) {
    // Its code stays loaded: a half-registered effect may hold pointers into it.
    return invalidArgument(path + ": its effect was not registered (a name already taken, or a spec() the "
                                  "vocabulary refuses; BLURMATCH_LOG=Diagnose:error says which)");
  }
  loaded.insert(key);
  return Status::ok();
}

}  // namespace blurmatch::estimation::model

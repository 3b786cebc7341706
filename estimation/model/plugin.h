// A user's own effect as a plugin: a shared library built outside blurmatch's
// source tree against an installed blurmatch (`cmake --install`, then
// `find_package(blurmatch)` and `target_link_libraries(mine PRIVATE
// blurmatch::plugin)`), loaded at run time with `--plugin FILE.so` by
// diagnose, estimate, composite and simulate. docs/tutorial-add-an-effect.md
// builds one.
//
// The plugin's one file: the effect class (estimation/model/effect.h) and, in
// place of BLURMATCH_REGISTER_EFFECT, one line
//
//   BLURMATCH_PLUGIN_EFFECT(SensorCrosstalk)
//
// which exports the version the plugin was built against and a function that
// registers the effect. The loader checks the version before it runs anything
// of the plugin's: the version is also written into the library as data (the
// tag, BLURMATCH_PLUGIN_TAG_PREFIX followed by the version), which the loader
// reads from the file before dlopen() runs the plugin's constructors; a plugin
// built against another blurmatch is refused with a message saying which (the
// effect interface is C++ and has no stable ABI), and none of its code runs.
#pragma once

#include <memory>
#include <string>

#include "config/status.h"
#include "config/version.h"
#include "estimation/model/effect.h"

// The effect interface's revision: bumped with every change to effect.h that a
// built plugin would not survive (with the version it makes the plugin's tag).
#define BLURMATCH_PLUGIN_ABI "1"

// What precedes the version in the plugin's tag (data in the library, read from the file).
#define BLURMATCH_PLUGIN_TAG_PREFIX "blurmatch-plugin-built-against:"

#define BLURMATCH_PLUGIN_EFFECT(Class)                                                                    \
  extern "C" __attribute__((visibility("default"), used)) const char blurmatch_plugin_tag[] =            \
      BLURMATCH_PLUGIN_TAG_PREFIX BLURMATCH_VERSION "/effect-abi-" BLURMATCH_PLUGIN_ABI;                 \
  extern "C" __attribute__((visibility("default"))) const char* blurmatch_plugin_built_against() {       \
    return BLURMATCH_VERSION "/effect-abi-" BLURMATCH_PLUGIN_ABI;                                        \
  }                                                                                                      \
  extern "C" __attribute__((visibility("default"))) bool blurmatch_plugin_register() {                   \
    return ::blurmatch::estimation::model::EffectRegistry::instance().add(                              \
        Class().name(), []() -> std::unique_ptr<::blurmatch::estimation::model::Effect> {                \
          return std::make_unique<Class>();                                                              \
        });                                                                                              \
  }

namespace blurmatch::estimation::model {

// What this blurmatch accepts: "<version>/effect-abi-<n>".
std::string pluginTag();

// Loads a plugin and registers its effect (once per path). InvalidArgument
// naming the file: not a shared library, no tag (not a blurmatch plugin, or one
// built before the tag) or built against another blurmatch (both found in the
// file, before any of the plugin's code runs), not loadable (dlopen's reason),
// or its effect refused by the registry (a name taken, a bad spec()); NotFound
// when the file is missing.
Status loadEffectPlugin(const std::string& path);

}  // namespace blurmatch::estimation::model

// The physical effects a hw_sim frame renders beyond defocus and linear motion:
// each one a registered simulator effect (hw_sim/effects/sim_effect.h, one file
// each under hw_sim/effects/), with its parameters read and written by the
// vocabulary's description (config/effect_vocabulary.h, docs/effects.md: names,
// parameters, bounds and JSON form come from there).
// In scene files and truth.jsonl: "effects": {"name": {params}}.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"
#include "hw_sim/effects/sim_effect.h"
#include "hw_sim/key_tree.h"

namespace blurmatch::hwsim {

class EffectSet {
 public:
  // The effects, in the order of image formation (SimEffectRegistry::order).
  const std::vector<ActiveEffect>& effects() const { return effects_; }
  bool empty() const { return effects_.empty(); }
  // The values of the effect `name`, or nullptr when the set lacks it.
  const SimParams* find(const std::string& name) const;
  // Adds (or replaces) an effect's values.
  void set(const SimEffect* effect, SimParams params);
  // The same for the registered effect `name` (its values in the order of its
  // parameters); InvalidArgument naming it when no effect has that name, the
  // count of values is not its parameters' or checkParams refuses them.
  Status set(const std::string& name, SimParams params);

  // {"name": {params}}; {} when empty. Optional parameters left out are left
  // out (resolve them first with withPrincipalPoint() for truth).
  nlohmann::json toJson() const;
  // `over`'s effects replace this set's effects of the same name; a parameter
  // that comes from the lens (vocab::Default::kFromLens) and `over` leaves out
  // keeps this set's value.
  EffectSet mergedWith(const EffectSet& over) const;
  // Optional parameters left out filled in: a centre (vocab::Default::
  // kPrincipalPointX / Y) with the camera's principal point; one from the lens
  // (kFromLens) with the lens's focus distance.
  EffectSet withPrincipalPoint(double cx, double cy) const;
  EffectSet withLensFocus(double focusM) const;
  // The first parameter from the lens that is still left out, as
  // "effects.<name>.<key>", or nullopt.
  std::optional<std::string> missingFromLens() const;

  // The hooks of every effect, in order (sim_effect.h).
  void applyLens(std::array<double, 5>& distortion) const;
  SimPsf psf() const;
  double effectiveExposureUs(double reportedUs) const;
  // A message naming the effect's key when a frame cannot be rendered with
  // these effects, or nullopt.
  std::optional<std::string> checkFrame(const SimFrameFacts& facts) const;

 private:
  // Each parameter left out (NaN) replaced by value(its default kind); NaN keeps it out.
  EffectSet withDefaults(const std::function<double(vocab::Default)>& value) const;
  std::vector<ActiveEffect> effects_;
};

// The names hw_sim renders (the registry's: built-in, then plugins'), in order.
std::vector<std::string> knownEffectNames();

// Parses obj (an "effects" mapping at `path`). Errors name the effect and key:
// "effects.gaussian_blur.sigma_px: must be >= 0 (got -1)",
// "effects.foo: unknown effect (known: ...)".
Expected<EffectSet> parseEffects(const KeyTree& tree, const nlohmann::json& obj, const std::string& path);

}  // namespace blurmatch::hwsim

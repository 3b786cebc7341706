// The physical effects hw_sim renders beyond defocus and linear motion: the
// vocabulary's (config/effect_vocabulary.h, docs/effects.md: names, parameters,
// bounds and JSON form come from there) plus hw_sim's own `sensor_crosstalk`
// (asymmetric charge leak to the right neighbour, which the vocabulary lacks).
// In scene files and truth.jsonl: "effects": {"name": {params}}.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"
#include "hw_sim/key_tree.h"

namespace blurmatch::hwsim {

struct VignettingSpec {
  double k1 = 0, k2 = 0;
  std::optional<double> cx, cy;  // default: the principal point
};

struct EffectSet {
  std::optional<double> responseGamma;                 // response_curve.gamma
  std::optional<VignettingSpec> vignetting;            // vignetting.{k1, k2, cx, cy}
  std::optional<double> defocusFocusM;                 // defocus_gradient.focus_m
  bool defocusGradient = false;                        // defocus_gradient listed (focus may come from the lens)
  std::optional<double> gaussianSigmaPx;               // gaussian_blur.sigma_px
  std::optional<std::array<double, 5>> lensDistortion; // lens_distortion.coeffs
  std::optional<double> exposureOffsetUs;              // exposure_offset.offset_us
  std::optional<double> crosstalkFraction;             // sensor_crosstalk.fraction

  // {"name": {params}}; {} when empty. Vignetting's centre is written as given
  // (resolve it first with resolvedVignetting for truth).
  nlohmann::json toJson() const;
  // `over`'s effects replace this set's effects of the same name.
  EffectSet mergedWith(const EffectSet& over) const;
};

// The names hw_sim renders: the vocabulary's beyond the base model
// (config/effect_vocabulary.h), then its own sensor_crosstalk.
std::vector<std::string> knownEffectNames();

// Parses obj (an "effects" mapping at `path`). Errors name the effect and key:
// "effects.gaussian_blur.sigma_px: must be >= 0 (got -1)",
// "effects.foo: unknown effect (known: ...)".
Expected<EffectSet> parseEffects(const KeyTree& tree, const nlohmann::json& obj, const std::string& path);

}  // namespace blurmatch::hwsim

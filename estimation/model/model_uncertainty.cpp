#include "estimation/model/model_uncertainty.h"

#include <cmath>

#include "config/config_text.h"
#include "estimation/model/effect.h"

namespace blurmatch::estimation::model {

ModelUncertainty modelUncertainty(const std::vector<ModelEffect>& effects,
                                  const std::vector<std::vector<double>>& sigmas, const ApplyContext& context) {
  using config_detail::formatNumber;
  ModelUncertainty out;
  std::vector<std::string> withoutSigma;
  for (size_t e = 0; e < effects.size(); ++e) {
    auto made = EffectRegistry::instance().make(effects[e].name);
    if (!made) continue;  // (create() has said so already)
    const Effect& fx = **made;
    const unsigned hooks = fx.hooks();
    // Only what the estimate applies can move its r, l and theta: the
    // response, the gain field, the psf hooks (AppliedCameraModel). A
    // distortion hook's coefficients are the model's distortion, which the
    // verb takes as the lens (its sigmas: CameraModelFile::distortionSigma).
    if (!(hooks & (Effect::kResponseHook | Effect::kGainHook | Effect::kPsfHook))) continue;
    const auto& params = fx.params();
    for (size_t i = 0; i < effects[e].values.size() && i < params.size(); ++i) {
      const std::string name = effects[e].name + "." + params[i].name;
      const double sigma = e < sigmas.size() && i < sigmas[e].size() ? sigmas[e][i] : std::nan("");
      if (!(sigma > 0) || !std::isfinite(sigma)) {
        withoutSigma.push_back(name);
        continue;
      }
      const double value = effects[e].values[i];
      ParameterShift shift;
      shift.name = name, shift.value = value, shift.sigma = sigma, shift.hooks = hooks;
      // +sigma, or -sigma where that leaves the parameter's bounds (or the
      // shifted model cannot be applied: a response no longer increasing).
      for (double dir : {1.0, -1.0}) {
        const double moved = value + dir * sigma;
        if (moved < params[i].lower || moved > params[i].upper) continue;
        std::vector<ModelEffect> shifted = effects;
        shifted[e].values[i] = moved;
        auto made2 = AppliedCameraModel::create(shifted, context, "");
        if (!made2) continue;
        shift.step = dir * sigma;
        shift.shifted = std::move(*made2);
        break;
      }
      if (!shift.shifted) {
        out.notes.push_back(name + " " + formatNumber(value) + " +- " + formatNumber(sigma) +
                            ": the model moved by its sigma either way cannot be applied; its uncertainty is not carried");
        continue;
      }
      out.shifts.push_back(std::move(shift));
    }
  }
  if (!withoutSigma.empty()) {
    std::string list;
    for (const auto& n : withoutSigma) list += (list.empty() ? "" : ", ") + n;
    out.notes.push_back("no sigma for " + list +
                        " (a model file without them): the intervals do not carry its uncertainty");
  }
  return out;
}

}  // namespace blurmatch::estimation::model

// The camera model's own uncertainty, for the estimate: each fitted parameter
// of the model that has a sigma (`diagnose --save-model` writes one beside each
// value), as the applied model with that one parameter moved by its sigma.
// The estimator refits nothing with them: at each frame's fit it evaluates the
// joint cost's gradient with the shifted model (its extra Gaussian, its r scale
// across the marker, the frame linearised and divided by its gain field) and
// solves for the shift of (r, l, theta) that one sigma of the parameter causes
// (the implicit function theorem on the fit's normal equations), then adds
// their squares to the frame's covariance and widens its intervals
// (psf_fit.h, ModelPerturbation; docs/camera-model.md, "The model's own
// uncertainty").
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "estimation/model/applied_model.h"

namespace blurmatch::estimation::model {

struct ParameterShift {
  std::string name;   // "gaussian_blur.sigma_px", "vignetting.k1", ...
  double value = 0;   // the fitted value
  double sigma = 0;   // its 1-sigma (> 0)
  double step = 0;    // the shift the model below was made with: +sigma, or -sigma where +sigma leaves the bounds
  unsigned hooks = 0; // the effect's hooks (Effect::Hook bits): what the shift can change
  std::shared_ptr<const AppliedCameraModel> shifted;
};

struct ModelUncertainty {
  std::vector<ParameterShift> shifts;
  // What is not carried, one line each: a parameter without a sigma (an older
  // model file), one whose shifted model cannot be applied.
  std::vector<std::string> notes;
  bool empty() const { return shifts.empty(); }
};

// The shifts of every parameter of `effects` whose sigma (`sigmas[e][i]`, the
// same shape as the values; NaN or <= 0: none) is known, each a model built as
// `applied` was (AppliedCameraModel::create with `context`). Parameters whose
// shift changes nothing the estimate applies (a taps hook's) are left out.
ModelUncertainty modelUncertainty(const std::vector<ModelEffect>& effects,
                                  const std::vector<std::vector<double>>& sigmas, const ApplyContext& context);

}  // namespace blurmatch::estimation::model

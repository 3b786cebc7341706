// The camera model file (session/camera_model_file.h) between the verbs: made
// from a diagnosis (`diagnose --save-model`), and applied to the estimator
// (`estimate --model`, `composite --model`, `run --model`). The one place where
// the verbs learn what a model's effects mean for them.
#pragma once

#include <string>

#include "config/status.h"
#include "estimation/camera_model.h"
#include "estimation/diagnose/diagnose.h"
#include "estimation/estimator.h"
#include "session/camera_model_file.h"
#include "session/session.h"

namespace blurmatch::app {

// What `diagnose` learned, as a camera model: the session's intrinsics with a
// fitted lens_distortion folded into the distortion, every fitted session
// effect with its sigma, the noise and the fit's statistics.
session::CameraModelFile cameraModelFromDiagnosis(const estimation::diagnose::DiagnoseResult& result,
                                                  const session::SessionInfo& info, const std::string& sessionDir);

// Applies `model` to a session's estimate: the response is linearised, the
// vignetting divided out, the extra Gaussian added to the PSF, the model's
// distortion used for the geometry (`camera`'s, when the model has one). Returns
// a line saying what it used ("response_curve gamma 2.2, vignetting ...").
// InvalidArgument when the model's camera is not the session's (another size).
Expected<std::string> applyCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info,
                                       estimation::EstimatorOptions& options, estimation::CameraModel* camera);

}  // namespace blurmatch::app

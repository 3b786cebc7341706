// The camera model file (session/camera_model_file.h) between the verbs: made
// from a diagnosis (`diagnose --save-model`), and applied to the estimator
// (`estimate --model`, `composite --model`, `run --model`) and to a simulated
// scene (`simulate --model`). The one place where the verbs learn what a
// model's effects mean for them.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "config/status.h"
#include "estimation/camera_model.h"
#include "estimation/diagnose/diagnose.h"
#include "estimation/estimator.h"
#include "hw_sim/scene.h"
#include "session/camera_model_file.h"
#include "session/session.h"

namespace blurmatch::app {

// What `diagnose` learned, as a camera model: the session's intrinsics with a
// fitted lens_distortion folded into the distortion, every fitted session
// effect with its sigma, the noise and the fit's statistics.
session::CameraModelFile cameraModelFromDiagnosis(const estimation::diagnose::DiagnoseResult& result,
                                                  const session::SessionInfo& info, const std::string& sessionDir);

// How far a model's intrinsics may be from the session's before it is called
// another camera's: 0.5 % of the focal length (a calibration's own spread is
// about 0.1 %), 1.5 px in the principal point.
inline constexpr double kModelFocalTolerance = 0.005;
inline constexpr double kModelCentreTolerancePx = 1.5;

// A camera model against the camera of a session. Refusals: another size, bit
// depth or pixel format. Warnings: intrinsics beyond the tolerances above,
// another serial (or device id, where either has no serial). Notes: what could
// not be checked (an old file without the record, a diagnosis JSON, a session
// without calibration).
struct CameraMatch {
  std::vector<std::string> refusals, warnings, notes;
};
CameraMatch matchCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info);

// The one loader of a verb's `--model FILE` (estimate, composite, run): a
// camera model file or a diagnosis JSON (session::readModelArgument), checked
// against the session's camera (matchCameraModel). A refusal is an
// InvalidArgument naming the file and what differs, unless `acceptForeign`
// (`--foreign-model`) takes a model of another bit depth or pixel format (never
// of another size); warnings and notes go to `messages` as
// "blurmatch VERB: warning: camera model FILE: ...".
Expected<session::CameraModelFile> loadCameraModel(const std::string& path, const session::SessionInfo& info,
                                                   const std::string& verb, bool acceptForeign, std::ostream& messages);

// The camera model applied through its effects (estimation/model/applied_model.h),
// for a session's camera (its size, its principal point where calibrated, else
// the model's, its full scale 2^bits - 1): `options.cameraModel` is set (the
// response linearised, the gain field divided out, the psf hooks' extra
// Gaussian and r's variation with depth), and the model's distortion (with
// what distortion hooks add) used for the geometry (`camera`'s, when the model
// has one). Effects with a hook in `leaveOut` (Effect::Hook bits: a verb's
// switch) are left out, and said so. Returns a line saying what it used
// ("response_curve gamma 2.2, vignetting k1 ..."), then "; not applied: ..."
// for what no verb applies (a linear hook). InvalidArgument when the model's
// camera is not the session's (another size), or AppliedCameraModel::create's.
Expected<std::string> applyCameraModel(const session::CameraModelFile& model, const session::SessionInfo& info,
                                       estimation::EstimatorOptions& options, estimation::CameraModel* camera,
                                       unsigned leaveOut = 0);

// A scene as the model's camera would see it (`simulate --model`): the model's
// intrinsics and whole distortion become the scene's calibration (recorded in
// session.json), its bit depth the sensor's, each of its effects a scene-wide
// effect replacing the scene's own of that name (so truth.jsonl carries them),
// and its noise the sensor's (the linear signal's where the model has a
// response): gain 1 / shot_dn2_per_dn e-/DN, read noise read_dn times that.
// The illumination is rescaled so that the paper keeps the DN level the scene
// gave it. Returns what it changed, one line. InvalidArgument naming `source`
// when the sizes differ or a frame no longer fits the frame (validateFrame).
Expected<std::string> applyCameraModelToScene(const session::CameraModelFile& model, const std::string& source,
                                              hwsim::Scene& scene);

}  // namespace blurmatch::app

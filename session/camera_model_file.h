// The camera model file (docs/camera-model.md): what `blurmatch diagnose
// --save-model FILE` learned about a camera, for every verb that takes
// `--model FILE` (estimate, composite, run, simulate). YAML, format
// "blurmatch.camera_model/1"; this is its one reader and its one writer.
//
//   format: blurmatch.camera_model/1
//   created_by: blurmatch diagnose
//   session: /data/session-01          # the session it was fitted on
//   camera: {width: 640, height: 480, bit_depth: 8,
//            pixel_format: Mono8, source: "aravis:...",   # the camera it came from
//            device_id: ..., serial: ...,                 # where the session has them
//            fx: 500, fy: 500, cx: 319.5, cy: 239.5,
//            distortion: [k1, k2, p1, p2, k3],        # the calibration's + the fitted lens_distortion
//            distortion_sigma: [...]}                 # of the fitted part (0: calibrated, not fitted)
//   model: [defocus, motion, pixel_aperture, photometry, response_curve]
//   effects:                           # each fitted session effect, its vocabulary JSON form
//     response_curve: {gamma: 2.2, gamma_sigma: 0.004}
//   noise: {read_dn: 1.1, shot_dn2_per_dn: 0.02}      # output signal, measured on the plateaus
//   noise_linear: {read_dn: ..., shot_dn2_per_dn: ...} # linear signal, when the model has a response
//   fit: {chi2_dof: 1.01, frames: 8, pixels: 123456}
//
// Effects are named and parameterised by the vocabulary
// (config/effect_vocabulary.h): a file naming an unknown effect or parameter,
// or a value outside its bounds, is refused with the key at fault.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "config/status.h"
#include "session/session.h"

namespace blurmatch::session {

inline constexpr const char* kCameraModelFormat = "blurmatch.camera_model/1";

struct CameraModelFile {
  std::string createdBy = "blurmatch diagnose";
  std::string session;  // the session folder it was fitted on
  int width = 0, height = 0, bitDepth = 8;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  // The record of the camera it came from (with the size, bit depth and
  // intrinsics above): absent in files written before models recorded it.
  struct CameraRecord {
    std::string pixelFormat;  // "Mono8", ...
    std::string source;       // the session's source: "aravis:<device id>", "hw_sim:<scene>"
    std::string deviceId, serial;  // empty where the session has none
  };
  std::optional<CameraRecord> record;
  std::array<double, 5> distortion{};       // OpenCV (k1, k2, p1, p2, k3), everything known
  std::array<double, 5> distortionSigma{};  // of the fitted part
  std::vector<std::string> model;           // the fitted model's effects, base included
  struct Effect {
    std::string name;
    std::vector<double> values, sigmas;  // in the vocabulary's parameter order
  };
  std::vector<Effect> effects;  // session effects beyond the base model (lens_distortion folded into distortion)
  double readDn = 0, shotDn2PerDn = 0;  // the noise in the output signal
  std::optional<std::array<double, 2>> noiseLinear;  // read_dn, shot_dn2_per_dn in the linear signal
  double chi2Dof = 0;
  int frames = 0;
  long long pixels = 0;

  // The effect's values, or null when the model has no such effect.
  const std::vector<double>* values(const std::string& effect) const;
  // One parameter of an effect (by the vocabulary's name), if the model has it.
  std::optional<double> value(const std::string& effect, const std::string& param) const;
  bool hasDistortion() const;
};

// The record of the camera a session was taken with (pixel format, source,
// device id and serial from session.json's acquisition block where it has one).
CameraModelFile::CameraRecord cameraRecordOf(const SessionInfo& info);

// Writes the file atomically. IoError naming the path.
Status writeCameraModel(const std::string& path, const CameraModelFile& model);
// Reads and checks a file. InvalidArgument naming the file, line and key
// (an unknown format, effect or parameter, a value out of bounds); NotFound.
Expected<CameraModelFile> readCameraModel(const std::string& path);
// The same from text (`source` names it in errors).
Expected<CameraModelFile> parseCameraModel(const std::string& text, const std::string& source);

// What a `blurmatch diagnose --json` file says of the camera, as a camera
// model: the session's camera (from `info`) with every fitted session effect
// beyond the base model, a fitted lens_distortion added to the calibration's.
// The diagnosis carries no noise model (readDn and shotDn2PerDn stay 0).
// InvalidArgument naming `source` when it is not diagnose output.
Expected<CameraModelFile> cameraModelFromDiagnosisJson(const std::string& text, const std::string& source,
                                                       const SessionInfo& info);

// A verb's `--model FILE`: a camera model file (YAML), or the diagnosis JSON
// that `composite --model` has always taken (a file whose first character is
// `{`), read by the functions above.
Expected<CameraModelFile> readModelArgument(const std::string& path, const SessionInfo& info);

}  // namespace blurmatch::session

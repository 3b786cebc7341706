// A hw_sim scene: camera, marker, lighting, noise, effects and frames, read
// from a YAML file (docs/hw_sim.md has every key). Frames are listed (the keys
// of truth.jsonl plus exposure_us, dt_ns) or come from a trajectory (linear or
// circular motion; the motion blur is the marker centre's image motion during
// each exposure, the defocus given or from a thin lens).
//
// parseScene validates everything, including each frame's geometry, so that a
// scene that parses can be rendered and written without a failure half-way.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/status.h"
#include "hw_sim/camera_model.h"
#include "hw_sim/colour.h"
#include "hw_sim/effects.h"
#include "hw_sim/marker_painter.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"

namespace blurmatch::hwsim {

inline constexpr uint64_t kDefaultSeed = 20240611;
inline constexpr int64_t kDefaultStartNs = 1700000000000000000;

struct FrameSpec {
  int64_t index = 0;
  double rPx = 0, lPx = 0, thetaRad = 0;  // PSF at the marker centre; theta in [0, pi)
  std::array<double, 3> rvec{}, tvec{};
  double exposureUs = 10000;              // reported exposure
  int64_t timestampNs = kDefaultStartNs;  // start of exposure
  EffectSet effects;                      // scene-wide merged with the frame's own
  // +1: the marker beyond the green channel's plane of best focus, -1 in front
  // of it (docs/effects.md: the sign axial chromatic aberration goes by).
  int defocusSign = 1;
  std::string where;                      // "frames[3]" / "trajectory frame 3", for messages
};

struct Scene {
  std::string name = "scene";
  uint64_t seed = kDefaultSeed;
  PinholeCamera camera;  // as session.json records it (no hidden lens_distortion)
  MarkerLook marker;     // the albedos are the green channel's (a monochrome camera's)
  // A colour camera (docs/hw_sim.md, "Colour cameras"): its PFNC format, Bayer
  // (the four patterns, 8 to 16 bit) or RGB8; none: monochrome, Mono<bit_depth>.
  std::optional<PixelFormat> colourFormat;
  // The marker's albedos per channel R, G, B (G equals marker's), and the
  // light's colour relative to green (the paper's electrons are the green's).
  Rgb inkRgb{0.05, 0.05, 0.05}, paperRgb{0.85, 0.85, 0.85}, backgroundRgb{0.3, 0.3, 0.3};
  Rgb lightRgb{1, 1, 1};
  bool colour() const { return colourFormat.has_value(); }
  double paperElectrons = 6000;              // the paper's mean electrons at the reference exposure
  std::optional<double> referenceExposureUs; // absent: each frame's reported exposure
  SensorModel sensor;
  RenderSettings render;
  std::vector<FrameSpec> frames;
};

// Parses and validates a scene. `source` names the file in errors. Errors are
// InvalidArgument "<source> line N: <key path>: <what is wrong>".
Expected<Scene> parseScene(std::string_view yamlText, const std::string& source);

// Reads the photometry a simulated session's session.json keeps under "hw_sim"
// (illumination, noise, render, marker albedos) onto `scene`, by the scene
// parser's own rules and ranges: a replay renders only what a scene could.
// InvalidArgument naming `source` and the key.
Status readSimulatorBlock(const nlohmann::json& hwSim, const std::string& source, Scene& scene);

// The noise a scene may render with, by the scene parser's own ranges: full
// well 1..1e7 e-, read noise 0..1e4 e- rms, gain in (0, 1e6] e-/DN (a noise model
// read from elsewhere, e.g. simulate --model's camera model, goes through it).
// InvalidArgument "<where>: ..." naming the field.
Status validateSensorNoise(const SensorModel& sensor, const std::string& where);

// The embedded default scene (config/scenes/default.yaml, compiled in).
std::string_view defaultSceneYaml();

// Checks one frame against the scene: PSF parameters, exposure, the marker in
// front of the camera, facing it, and its quiet zone entirely inside the frame
// (rendered with the frame's lens_distortion). InvalidArgument naming frame.where.
Status validateFrame(const Scene& scene, const FrameSpec& frame);

// The camera the frame is rendered through: the scene's distortion plus the
// frame's lens_distortion coefficients (element-wise).
PinholeCamera renderCamera(const Scene& scene, const FrameSpec& frame);

// `camera` with its image magnified by 1 + lateral about the principal point
// (a colour channel under chromatic_aberration's lateral).
PinholeCamera magnified(const PinholeCamera& camera, double lateral);

// The frame's effects with their optional parameters resolved for rendering
// (a centre left out: the scene camera's principal point).
EffectSet renderEffects(const Scene& scene, const FrameSpec& frame);

// The marker as channel c (0 R, 1 G, 2 B) sees it: the channel's albedos.
MarkerLook channelLook(const Scene& scene, int c);

// Truth's "effects" for a frame: every effect with its parameters, as
// rendered (renderEffects).
nlohmann::json truthEffects(const Scene& scene, const FrameSpec& frame);

}  // namespace blurmatch::hwsim

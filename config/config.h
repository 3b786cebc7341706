// The YAML configuration: camera, rig and model documents with embedded defaults.
//
// Each document has defaults compiled into the library (config/defaults/*.yaml,
// `blurmatch config show`). Loading a user's file starts from the defaults and
// overrides them key by key; unknown keys, wrong types and bad enum values are
// errors that name the file, the line and the key path:
//
//   rig.yaml line 7: unknown key trigger.lien (did you mean line?)
//   camera.yaml line 3: pixel_format: "Mono9" is not one of Mono8, Mono10, Mono12, Mono16, BayerRG8, ...
//
// Validation then negotiates, as libcamera does: Valid, Adjusted (the config was
// changed in place, and each message says what and why) or Invalid (each message
// names the key path and the allowed range):
//
//   rig.trigger.pulse_width_us: 2000000 us exceeds the trigger period at 30 Hz (33333 us), using 16667 us
//   camera.exposure_us: -5 is out of range [1, 10000000]
//
// No exception escapes this API (yaml-cpp's are caught at the boundary).
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/status.h"

namespace blurmatch {

// Where a loaded document came from: its name (the path or the name given) and the
// line (1-based) of each key, by its path in the file ("trigger.rate_hz"). Not part
// of the configuration's value: two origins always compare equal.
struct ConfigOrigin {
  std::string name;
  std::map<std::string, int> lines;
  // The line of `keyPath`, or 0 if it was not in the file.
  int lineOf(const std::string& keyPath) const;
  friend bool operator==(const ConfigOrigin&, const ConfigOrigin&) { return true; }
};

// ---------------------------------------------------------------------------
// The camera document (camera.yaml, or the `camera:` section of a rig).

// The GenICam PFNC names a camera may be asked for: mono, the unpacked Bayer
// mosaics (the pattern names the colours of the top-left 2 x 2 block, row by
// row: BayerRG is R G / G B) and RGB8 (docs/session-format.md, "Colour cameras").
enum class PixelFormat {
  kMono8, kMono10, kMono12, kMono16,
  kBayerRG8, kBayerGR8, kBayerGB8, kBayerBG8,
  kBayerRG10, kBayerGR10, kBayerGB10, kBayerBG10,
  kBayerRG12, kBayerGR12, kBayerGB12, kBayerBG12,
  kBayerRG16, kBayerGR16, kBayerGB16, kBayerBG16,
  kRGB8,
};
// The colour filter pattern of a Bayer format; kNone for mono and RGB8.
enum class BayerPattern { kNone, kRG, kGR, kGB, kBG };
enum class TriggerActivation { kRisingEdge, kFallingEdge };

struct CameraTriggerConfig {
  bool enabled = false;          // mode: on | off
  std::string source = "Line1";  // Line0 .. Line7 | Software
  TriggerActivation activation = TriggerActivation::kRisingEdge;
  friend bool operator==(const CameraTriggerConfig&, const CameraTriggerConfig&) = default;
};

// The member initialisers only make a value; the defaults are defaultCameraConfig().
struct CameraConfig {
  std::string deviceId;  // empty: the first camera found (the simulated one when there is no other)
  PixelFormat pixelFormat = PixelFormat::kMono8;
  int width = 0;
  int height = 0;
  int offsetX = 0;
  int offsetY = 0;
  double exposureUs = 0;
  double gainDb = 0;
  double frameRateHz = 0;
  int packetSize = 0;       // GigE Vision packet size in bytes; 0 = negotiated by Aravis
  std::string calibration;  // OpenCV calibration YAML or ROS camera_info; empty = none
  CameraTriggerConfig trigger;
  ConfigOrigin origin;
  friend bool operator==(const CameraConfig&, const CameraConfig&) = default;
};

// ---------------------------------------------------------------------------
// The rig document (rig.yaml).

enum class TriggerBackend { kGpiod, kSim, kNone };

struct RigTriggerConfig {
  TriggerBackend backend = TriggerBackend::kSim;
  std::string chip;  // "/dev/gpiochip0", or a chip name or label
  int line = 0;      // output line offset
  double rateHz = 0;
  double pulseWidthUs = 0;
  std::optional<int> strobeLine;  // input line where the camera's strobe is read back
  // On a rig of several cameras, the device ID of the one whose strobe output
  // is wired to strobeLine (its pulses are that camera's alone); empty: the
  // rig's one camera.
  std::string strobeCamera;
  friend bool operator==(const RigTriggerConfig&, const RigTriggerConfig&) = default;
};

struct MarkerConfig {
  double sizeM = 0;  // side of the black body, metres
  int id = 0;        // 0..255
  friend bool operator==(const MarkerConfig&, const MarkerConfig&) = default;
};

struct OutputConfig {
  std::string directory;
  int pngCompression = 1;  // zlib 0..9
  friend bool operator==(const OutputConfig&, const OutputConfig&) = default;
};

struct RigConfig {
  CameraConfig camera;  // its own origin is empty: lines are in the rig's origin ("camera.width")
  // A rig of several cameras fired by the one trigger: `cameras:`, a list of
  // camera blocks, each read over `camera:` (which then holds what they share).
  // Empty: the rig's one camera is `camera`. Lines: "cameras[0].device_id".
  std::vector<CameraConfig> cameras;
  RigTriggerConfig trigger;
  MarkerConfig marker;
  OutputConfig output;
  ConfigOrigin origin;
  friend bool operator==(const RigConfig&, const RigConfig&) = default;
};

// ---------------------------------------------------------------------------
// The model document (model.yaml).

enum class PsfFamily { kExact, kPaper };
enum class MotionModel { kFrame, kExposure };

struct ModelConfig {
  PsfFamily psfFamily = PsfFamily::kExact;
  int edgeDirections = 0;
  double profileHalfLengthPx = 0;
  std::vector<std::string> effects;  // names from docs/effects.md beyond the base model
  MotionModel motion = MotionModel::kFrame;
  ConfigOrigin origin;
  friend bool operator==(const ModelConfig&, const ModelConfig&) = default;
};

// ---------------------------------------------------------------------------
// Enum names as they are written in the YAML files.

std::string_view pixelFormatName(PixelFormat f);  // "Mono8"
std::string_view triggerActivationName(TriggerActivation a);  // "RisingEdge"
std::string_view triggerBackendName(TriggerBackend b);  // "gpiod"
std::string_view psfFamilyName(PsfFamily f);  // "exact"
std::string_view motionModelName(MotionModel m);  // "frame"
// Significant bits per sample of a pixel format: 8, 10, 12 or 16 (RGB8: 8 per channel).
int pixelFormatBitDepth(PixelFormat f);
// The format of a PFNC name ("BayerGB12"); nullopt for a name not listed above.
std::optional<PixelFormat> pixelFormatFromName(std::string_view name);
BayerPattern pixelFormatBayerPattern(PixelFormat f);
std::string_view bayerPatternName(BayerPattern p);  // "RG", "GR", "GB", "BG"; "" for kNone
// Bayer or RGB8.
bool pixelFormatIsColour(PixelFormat f);
// Samples per pixel as stored: 3 for RGB8, else 1 (a mosaic is one channel).
int pixelFormatChannels(PixelFormat f);

// The effect names model.effects accepts: the vocabulary's modelled effects
// beyond the base model (config/effect_vocabulary.h, plugins' included).
std::vector<std::string> knownEffectNames();
// The base model's names (always on, so not listed in model.effects).
std::vector<std::string> baseEffectNames();

// ---------------------------------------------------------------------------
// Defaults, loading and writing.

// The embedded defaults (config/defaults/*.yaml). They are checked by the tests;
// should the embedded text ever fail to parse, this aborts with a message (a build bug).
CameraConfig defaultCameraConfig();
RigConfig defaultRigConfig();
ModelConfig defaultModelConfig();

// Loads a file over the defaults. Returns NotFound if the file is missing, IoError
// if it cannot be read, InvalidArgument for a YAML syntax error, an unknown key, a
// wrong type or a bad enum value (every error found, one per line, each naming the
// file, line and key path). The result is not validated: call validate().
Expected<CameraConfig> loadCameraConfig(const std::filesystem::path& path);
Expected<RigConfig> loadRigConfig(const std::filesystem::path& path);
Expected<ModelConfig> loadModelConfig(const std::filesystem::path& path);

// The same for YAML text; `name` is what messages call it ("rig.yaml"). A relative
// calibration path is kept as written (from a file it is made relative to the file's folder).
Expected<CameraConfig> loadCameraConfigFromString(std::string_view text, std::string_view name);
Expected<RigConfig> loadRigConfigFromString(std::string_view text, std::string_view name);
Expected<ModelConfig> loadModelConfigFromString(std::string_view text, std::string_view name);

// Every key of the document as YAML, loadable again to the same configuration.
std::string toYaml(const CameraConfig& config);
std::string toYaml(const RigConfig& config);
std::string toYaml(const ModelConfig& config);

// ---------------------------------------------------------------------------
// Validation.

enum class ValidationState { kValid = 0, kAdjusted, kInvalid };
std::string_view validationStateName(ValidationState s);  // "valid", "adjusted", "invalid"

struct ValidationMessage {
  ValidationState kind = ValidationState::kAdjusted;  // kAdjusted or kInvalid
  std::string keyPath;  // "rig.trigger.pulse_width_us"
  std::string text;     // "2000000 us exceeds the trigger period at 30 Hz (33333 us), using 16667 us"
  std::string source;   // the file's name, if the key was in a file
  int line = 0;         // its line there, 0 if the value is a default
  // "rig.yaml line 9: rig.trigger.pulse_width_us: 2000000 us exceeds ..."
  std::string toString() const;
};

struct ValidationResult {
  ValidationState state = ValidationState::kValid;
  std::vector<ValidationMessage> messages;
  // Valid but probably not what was meant (a simulated trigger with a real
  // camera): said, changing neither the value nor the state.
  std::vector<ValidationMessage> warnings;

  bool usable() const { return state != ValidationState::kInvalid; }
  // Ok when usable; otherwise InvalidArgument listing the Invalid messages, one per line.
  Status toStatus() const;
  void add(ValidationMessage message);
};

// Checks a configuration and adjusts what can be adjusted in place (each adjustment
// is a message). Never fails otherwise: problems are messages of kind kInvalid.
ValidationResult validate(CameraConfig& config);
ValidationResult validate(RigConfig& config);
ValidationResult validate(ModelConfig& config);

}  // namespace blurmatch

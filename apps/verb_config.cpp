// `blurmatch config show|check`: the effective configuration, and validating a file.
#include <filesystem>
#include <iostream>
#include <sstream>

#include "acquisition/calibration.h"
#include "apps/verb.h"
#include "config/config.h"
#include "config/files.h"
#include "config/limits.h"
#include "session/camera_model_file.h"

namespace blurmatch::app {
namespace {

enum class Kind { kRig, kCamera, kModel };

std::optional<Kind> kindFromName(const std::string& s) {
  if (s == "rig") return Kind::kRig;
  if (s == "camera") return Kind::kCamera;
  if (s == "model") return Kind::kModel;
  return std::nullopt;
}

// A document loaded (defaults merged with the file, if any), validated and written back.
struct Checked {
  ValidationResult validation;
  std::string yaml;
};

// The calibration file a camera section names is read as capture would read it:
// a file that exists but is no calibration (or is /dev/zero) is invalid here, not
// at the first capture.
void checkCalibrationFile(const CameraConfig& camera, const ConfigOrigin& origin, const std::string& key,
                          const std::string& keyPath, ValidationResult& result) {
  if (camera.calibration.empty() || !std::filesystem::is_regular_file(camera.calibration)) return;  // said by validate()
  auto intrinsics = acquisition::loadIntrinsics(camera.calibration, camera.width, camera.height);
  if (intrinsics) return;
  ValidationMessage m;
  m.kind = ValidationState::kInvalid;
  m.keyPath = keyPath;
  m.text = intrinsics.status().message();
  m.source = origin.name;
  m.line = origin.lineOf(key);
  result.add(m);
}
void checkCalibrationFile(const RigConfig& rig, ValidationResult& result) {
  checkCalibrationFile(rig.camera, rig.origin, "camera.calibration", "rig.camera.calibration", result);
}
void checkCalibrationFile(const CameraConfig& camera, ValidationResult& result) {
  checkCalibrationFile(camera, camera.origin, "calibration", "camera.calibration", result);
}
void checkCalibrationFile(const ModelConfig&, ValidationResult&) {}

template <typename Config>
Expected<Checked> check(Expected<Config> loaded) {
  if (!loaded) return loaded.status();
  Checked out;
  out.validation = validate(*loaded);
  checkCalibrationFile(*loaded, out.validation);
  out.yaml = toYaml(*loaded);
  return out;
}

Expected<Checked> loadAndCheck(Kind kind, const std::string& file) {
  switch (kind) {
    case Kind::kRig:
      return check(file.empty() ? Expected<RigConfig>(defaultRigConfig()) : loadRigConfig(file));
    case Kind::kCamera:
      return check(file.empty() ? Expected<CameraConfig>(defaultCameraConfig()) : loadCameraConfig(file));
    case Kind::kModel:
      return check(file.empty() ? Expected<ModelConfig>(defaultModelConfig()) : loadModelConfig(file));
  }
  return internalError("unknown configuration kind");
}

// A camera model file (`diagnose --save-model`, docs/camera-model.md) is told
// by its content, whatever its name (the loop's own is camera.yaml): a top-level
// `format: blurmatch.camera_model/...`.
bool isCameraModelFile(const std::string& path) {
  auto text = readFile(path, limits::kYamlBytes);
  if (!text) return false;
  std::istringstream lines(*text);
  for (std::string line; std::getline(lines, line);)
    if (line.rfind("format:", 0) == 0) return line.find("blurmatch.camera_model/") != std::string::npos;
  return false;
}

// `config check` of a camera model: read as every --model reads it.
int checkCameraModel(const std::string& path) {
  auto m = session::readCameraModel(path);
  if (!m) {
    std::cerr << "invalid: " << m.status().message() << "\n";
    std::cout << path << ": invalid\n";
    return kExitUsage;
  }
  std::cout << path << ": valid (camera model of a " << m->width << "x" << m->height << " " << m->bitDepth << "-bit";
  if (m->record) {
    std::cout << " " << m->record->pixelFormat << " camera";
    if (!m->record->serial.empty()) std::cout << ", serial " << m->record->serial;
    else if (!m->record->deviceId.empty()) std::cout << ", device " << m->record->deviceId;
    else if (!m->record->source.empty()) std::cout << ", " << m->record->source;
  } else {
    std::cout << " camera";
  }
  std::cout << "; effects:";
  if (m->effects.empty()) std::cout << " none beyond the base model";
  for (const auto& e : m->effects) std::cout << " " << e.name;
  if (m->hasDistortion()) std::cout << ", distortion";
  std::cout << ")\n";
  if (!m->record)
    std::cerr << "note: " << path << " records no camera beyond its size, bit depth and intrinsics (written before "
              << "models recorded their camera): the verbs cannot check its pixel format or serial\n";
  return kExitOk;
}

class ConfigVerb : public Verb {
 public:
  std::string name() const override { return "config"; }
  std::string summary() const override { return "Show the effective configuration, or check a file"; }
  int order() const override { return 20; }

  void configure(CLI::App& cmd) override {
    cmd.description(
        "The configuration has three YAML documents, each with defaults built in: rig (the camera\n"
        "section, the trigger line and rate, the marker, the output folder), camera and model.\n"
        "A file overrides the defaults key by key; unknown keys are errors. Validation may adjust\n"
        "values (saying what and why) or find them invalid (naming the key and its range).\n"
        "`config check` also checks a camera model file (`diagnose --save-model`), told by its\n"
        "format: line, as every --model reads it.\n"
        "Examples: blurmatch config show camera\n"
        "          blurmatch config check my_rig.yaml --kind rig\n"
        "          blurmatch config check camera.yaml        # a camera model");
    cmd.require_subcommand(1);
    show_ = cmd.add_subcommand("show", "Print the effective configuration (defaults merged with FILE) as YAML");
    show_->add_option("KIND", showKind_, "rig, camera or model (default rig); a lone FILE is a rig file");
    show_->add_option("FILE", showFile_, "A YAML file to merge over the defaults");
    show_->footer("Adjustments that validation made are listed on stderr; stdout stays YAML.\n"
                  "Example: blurmatch config show rig my_rig.yaml > effective.yaml");
    check_ = cmd.add_subcommand("check", "Validate a file: exit 0 if valid or adjusted, 2 if invalid");
    check_->add_option("FILE", checkFile_, "The YAML file")->required();
    check_->add_option("--kind", checkKind_,
                       "rig, camera, model or camera_model (default: a camera model file by its format: line, "
                       "else the file's name, else rig)")
        ->check(CLI::IsMember({"rig", "camera", "model", "camera_model"}));
  }

  int run() override {
    if (show_->parsed()) return runShow();
    return runCheck();
  }

 private:
  int runShow() {
    Kind kind = Kind::kRig;
    std::string file = showFile_;
    if (!showKind_.empty()) {
      if (auto k = kindFromName(showKind_)) {
        kind = *k;
      } else if (file.empty()) {
        file = showKind_;  // `config show FILE`: a rig file
      } else {
        return reportError("config show",
                           invalidArgument("\"" + showKind_ + "\" is not a kind: use rig, camera or model"));
      }
    }
    auto checked = loadAndCheck(kind, file);
    if (!checked) return reportError("config show", checked.status());
    if (!checked->validation.usable()) return reportError("config show", checked->validation.toStatus());
    for (const auto& m : checked->validation.messages) std::cerr << "adjusted: " << m.toString() << "\n";
    std::cout << "# blurmatch " << (kind == Kind::kRig ? "rig" : kind == Kind::kCamera ? "camera" : "model")
              << " configuration: " << (file.empty() ? "the built-in defaults" : "defaults merged with " + file)
              << "\n"
              << checked->yaml;
    return kExitOk;
  }

  int runCheck() {
    if (checkKind_ == "camera_model" || (checkKind_.empty() && isCameraModelFile(checkFile_)))
      return checkCameraModel(checkFile_);
    Kind kind = Kind::kRig;
    if (!checkKind_.empty()) {
      kind = *kindFromName(checkKind_);
    } else if (auto k = kindFromName(std::filesystem::path(checkFile_).stem().string())) {
      kind = *k;
    }
    auto checked = loadAndCheck(kind, checkFile_);
    if (!checked) return reportError("config check", checked.status());
    const ValidationResult& v = checked->validation;
    for (const auto& m : v.messages)
      std::cerr << (m.kind == ValidationState::kInvalid ? "invalid: " : "adjusted: ") << m.toString() << "\n";
    for (const auto& m : v.warnings) std::cerr << "warning: " << m.toString() << "\n";
    std::cout << checkFile_ << ": " << validationStateName(v.state) << "\n";
    return v.usable() ? kExitOk : kExitUsage;
  }

  CLI::App* show_ = nullptr;
  CLI::App* check_ = nullptr;
  std::string showKind_;
  std::string showFile_;
  std::string checkFile_;
  std::string checkKind_;
};

BLURMATCH_REGISTER_VERB(ConfigVerb)

}  // namespace
}  // namespace blurmatch::app

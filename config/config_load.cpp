// Loading the configuration documents: embedded defaults, then the user's file key by key.
#include "config/config.h"

#include <cstdlib>
#include <iostream>

#include "config/config_names.h"
#include "config/config_reader.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/log.h"

// The embedded defaults (config/defaults/*.yaml, see config/CMakeLists.txt).
extern const std::string_view blurmatchDefaultCameraYaml;
extern const std::string_view blurmatchDefaultRigYaml;
extern const std::string_view blurmatchDefaultModelYaml;

namespace blurmatch {
namespace {

using config_detail::MapReader;
using config_detail::ParseLog;

void readCamera(MapReader& r, CameraConfig& c) {
  r.readString("device_id", c.deviceId, /*allowNull=*/true);
  r.readEnum<PixelFormat>("pixel_format", c.pixelFormat, config_detail::pixelFormatNames());
  r.readInt("width", c.width);
  r.readInt("height", c.height);
  r.readInt("offset_x", c.offsetX);
  r.readInt("offset_y", c.offsetY);
  r.readDouble("exposure_us", c.exposureUs);
  r.readDouble("gain_db", c.gainDb);
  r.readDouble("frame_rate_hz", c.frameRateHz);
  r.readInt("packet_size", c.packetSize);
  r.readString("calibration", c.calibration, /*allowNull=*/true);
  MapReader t = r.section("trigger");
  t.readOnOff("mode", c.trigger.enabled);
  t.readString("source", c.trigger.source);
  t.readEnum<TriggerActivation>("activation", c.trigger.activation, config_detail::triggerActivationNames());
  t.finish();
}

void readRig(MapReader& r, RigConfig& c) {
  MapReader cam = r.section("camera");
  readCamera(cam, c.camera);
  cam.finish();
  // Each camera of a multi-camera rig over the shared `camera:` block.
  std::vector<MapReader> list = r.sectionList("cameras");
  c.cameras.clear();
  for (MapReader& one : list) {
    CameraConfig each = c.camera;
    readCamera(one, each);
    one.finish();
    c.cameras.push_back(std::move(each));
  }
  MapReader t = r.section("trigger");
  t.readEnum<TriggerBackend>("backend", c.trigger.backend, config_detail::triggerBackendNames());
  t.readString("chip", c.trigger.chip);
  t.readInt("line", c.trigger.line);
  t.readDouble("rate_hz", c.trigger.rateHz);
  t.readDouble("pulse_width_us", c.trigger.pulseWidthUs);
  t.readOptionalInt("strobe_line", c.trigger.strobeLine);
  t.readString("strobe_camera", c.trigger.strobeCamera);
  t.finish();
  MapReader m = r.section("marker");
  m.readDouble("size_m", c.marker.sizeM);
  m.readInt("id", c.marker.id);
  m.finish();
  MapReader o = r.section("output");
  o.readString("directory", c.output.directory);
  o.readInt("png_compression", c.output.pngCompression);
  o.finish();
}

void readModel(MapReader& r, ModelConfig& c) {
  r.readEnum<PsfFamily>("psf_family", c.psfFamily, config_detail::psfFamilyNames());
  r.readInt("edge_directions", c.edgeDirections);
  r.readDouble("profile_half_length_px", c.profileHalfLengthPx);
  r.readStringList("effects", c.effects);
  r.readEnum<MotionModel>("motion", c.motion, config_detail::motionModelNames());
}

// Reads `text` over `config` (which holds the defaults), recording lines in config.origin.
template <typename Config, typename ReadFn>
Expected<Config> loadOver(Config config, std::string_view text, std::string_view name, ReadFn read) {
  config.origin = ConfigOrigin{};
  config.origin.name = std::string(name);
  auto root = config_detail::parseYamlText(text, name);
  if (!root) return root.status();
  ParseLog log(config.origin);
  try {
    MapReader reader(*root, "", log);
    read(reader, config);
    reader.finish();
  } catch (const YAML::Exception& e) {  // not expected from a parsed tree; converted here all the same
    return invalidArgument(std::string(name) + ": cannot read the YAML: " + e.what());
  }
  BM_RETURN_IF_ERROR(log.toStatus());
  return config;
}

[[noreturn]] void embeddedDefaultsBroken(const Status& s) {
  std::cerr << "blurmatch: internal error: the embedded default configuration does not load: " << s.message()
            << "\n";
  std::abort();
}

template <typename Config>
Config valueOrAbort(Expected<Config> e) {
  if (!e) embeddedDefaultsBroken(e.status());
  Config c = std::move(e).value();
  c.origin = ConfigOrigin{};
  return c;
}

// A relative calibration path named in a file is taken relative to that file's folder.
void resolveCalibration(CameraConfig& camera, const ConfigOrigin& origin, const std::string& keyPath,
                        const std::filesystem::path& file) {
  if (camera.calibration.empty() || origin.lineOf(keyPath) == 0) return;
  std::filesystem::path p(camera.calibration);
  if (p.is_relative()) camera.calibration = (file.parent_path() / p).lexically_normal().string();
}

}  // namespace

CameraConfig defaultCameraConfig() {
  static const CameraConfig kDefaults = valueOrAbort(
      loadOver(CameraConfig{}, blurmatchDefaultCameraYaml, "defaults/camera.yaml", [](MapReader& r, CameraConfig& c) {
        readCamera(r, c);
      }));
  return kDefaults;
}

RigConfig defaultRigConfig() {
  static const RigConfig kDefaults = [] {
    RigConfig base;
    base.camera = defaultCameraConfig();
    return valueOrAbort(loadOver(base, blurmatchDefaultRigYaml, "defaults/rig.yaml", readRig));
  }();
  return kDefaults;
}

ModelConfig defaultModelConfig() {
  static const ModelConfig kDefaults =
      valueOrAbort(loadOver(ModelConfig{}, blurmatchDefaultModelYaml, "defaults/model.yaml", readModel));
  return kDefaults;
}

Expected<CameraConfig> loadCameraConfigFromString(std::string_view text, std::string_view name) {
  return loadOver(defaultCameraConfig(), text, name, readCamera);
}

Expected<RigConfig> loadRigConfigFromString(std::string_view text, std::string_view name) {
  return loadOver(defaultRigConfig(), text, name, readRig);
}

Expected<ModelConfig> loadModelConfigFromString(std::string_view text, std::string_view name) {
  return loadOver(defaultModelConfig(), text, name, readModel);
}

Expected<CameraConfig> loadCameraConfig(const std::filesystem::path& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
  BM_ASSIGN_OR_RETURN(CameraConfig c, loadCameraConfigFromString(text, path.string()));
  resolveCalibration(c, c.origin, "calibration", path);
  BM_LOG(Config, Info) << "loaded camera configuration " << path.string();
  return c;
}

Expected<RigConfig> loadRigConfig(const std::filesystem::path& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
  BM_ASSIGN_OR_RETURN(RigConfig c, loadRigConfigFromString(text, path.string()));
  resolveCalibration(c.camera, c.origin, "camera.calibration", path);
  for (size_t i = 0; i < c.cameras.size(); ++i) {
    const std::string key = "cameras[" + std::to_string(i) + "].calibration";
    if (c.origin.lineOf(key) > 0) resolveCalibration(c.cameras[i], c.origin, key, path);
    else if (c.origin.lineOf("camera.calibration") > 0) c.cameras[i].calibration = c.camera.calibration;
  }
  BM_LOG(Config, Info) << "loaded rig configuration " << path.string();
  return c;
}

Expected<ModelConfig> loadModelConfig(const std::filesystem::path& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
  BM_ASSIGN_OR_RETURN(ModelConfig c, loadModelConfigFromString(text, path.string()));
  BM_LOG(Config, Info) << "loaded model configuration " << path.string();
  return c;
}

}  // namespace blurmatch

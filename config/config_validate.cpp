// Validation that negotiates: Valid, Adjusted (in place, saying what and why) or Invalid.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <type_traits>

#include "config/config.h"
#include "config/config_text.h"
#include "config/limits.h"
#include "config/log.h"
#include "config/validators.h"

namespace blurmatch {
namespace {

using config_detail::formatNumber;
using config_detail::formatRounded;

// Adds messages for the keys of one section. `qualified` names the key for the user
// ("rig.camera."), `inFile` is its path in the document ("camera.") for the line.
class Checker {
 public:
  Checker(ValidationResult& result, std::string qualified, std::string inFile, const ConfigOrigin& origin)
      : result_(result), qualified_(std::move(qualified)), inFile_(std::move(inFile)), origin_(origin) {}

  Checker section(std::string_view name) const {
    return Checker(result_, qualified_ + std::string(name) + ".", inFile_ + std::string(name) + ".", origin_);
  }

  void invalid(std::string_view key, std::string text) { add(ValidationState::kInvalid, key, std::move(text)); }
  void adjusted(std::string_view key, std::string text) { add(ValidationState::kAdjusted, key, std::move(text)); }
  std::string name(std::string_view key) const { return qualified_ + std::string(key); }
  // True when the value of `key` was written in the file (not left to the defaults).
  bool fromFile(std::string_view key) const { return origin_.lineOf(inFile_ + std::string(key)) > 0; }

  // True when lo <= value <= hi; otherwise an Invalid message naming the range.
  template <typename T>
  bool inRange(std::string_view key, T value, T lo, T hi, std::string_view note = {}) {
    static_assert(std::is_arithmetic_v<T>);
    if (value >= lo && value <= hi) return true;
    std::string text = fmt(value);
    text.append(" is out of range [").append(fmt(lo)).append(", ").append(fmt(hi)).append("]");
    if (!note.empty()) text.append(" ").append(note);
    invalid(key, std::move(text));
    return false;
  }

 private:
  static std::string fmt(double v) { return formatNumber(v); }
  static std::string fmt(int v) { return std::to_string(v); }

  void add(ValidationState kind, std::string_view key, std::string text) {
    ValidationMessage m;
    m.kind = kind;
    m.keyPath = qualified_ + std::string(key);
    m.text = std::move(text);
    m.line = origin_.lineOf(inFile_ + std::string(key));
    if (m.line == 0 && key.find('[') != std::string_view::npos)  // "effects[2]": the list's line
      m.line = origin_.lineOf(inFile_ + std::string(key.substr(0, key.find('['))));
    if (m.line > 0) m.source = origin_.name;
    BM_LOG(Config, Info) << m.toString();
    result_.add(std::move(m));
  }

 public:
  // A shared validator's finding (config/validators.h), Invalid at its field.
  bool shared(const validators::Check& bad) {
    if (!bad) return true;
    invalid(bad->field, bad->text);
    return false;
  }

 private:
  ValidationResult& result_;
  std::string qualified_;
  std::string inFile_;
  const ConfigOrigin& origin_;
};

constexpr int kMaxImageSidePx = limits::kMaxImageSide;  // what every session is read with
constexpr int kMaxGpioLine = 1023;

bool isKnownTriggerSource(const std::string& s) {
  if (s == "Software") return true;
  return s.size() == 5 && s.rfind("Line", 0) == 0 && s[4] >= '0' && s[4] <= '7';
}

// The camera's own keys. A free-running camera (trigger off) must fit its exposure in a frame.
void checkCamera(CameraConfig& c, Checker ck) {
  ck.shared(validators::imageSize(c.width, c.height));
  ck.inRange("offset_x", c.offsetX, 0, kMaxImageSidePx);
  ck.inRange("offset_y", c.offsetY, 0, kMaxImageSidePx);
  const bool exposureOk = ck.inRange("exposure_us", c.exposureUs, 1.0, 10'000'000.0);
  ck.inRange("gain_db", c.gainDb, 0.0, 48.0);
  const bool rateOk = ck.inRange("frame_rate_hz", c.frameRateHz, 0.1, 1000.0);
  if (c.packetSize != 0) ck.inRange("packet_size", c.packetSize, 576, 9000, "(or 0 to let Aravis negotiate)");
  if (!c.calibration.empty()) {
    std::error_code ec;
    if (!std::filesystem::exists(c.calibration, ec))
      ck.invalid("calibration", "file " + c.calibration + " not found");
    else if (!std::filesystem::is_regular_file(c.calibration, ec))
      ck.invalid("calibration", c.calibration + " is not a regular file (a calibration is a YAML file)");
  }
  Checker tk = ck.section("trigger");
  if (!isKnownTriggerSource(c.trigger.source))
    tk.invalid("source", config_detail::quoteYaml(c.trigger.source) + " is not one of Line0 .. Line7, Software");

  if (!c.trigger.enabled && exposureOk && rateOk) {
    const double periodUs = 1e6 / c.frameRateHz;
    if (c.exposureUs > periodUs) {
      // The fastest rate that fits the exposure, rounded down to 0.001 Hz.
      const double rateHz = std::floor(1e6 / c.exposureUs * 1000.0) / 1000.0;
      ck.adjusted("frame_rate_hz", formatNumber(c.frameRateHz) + " Hz leaves " + formatRounded(periodUs) +
                                       " us per frame, less than the exposure of " + formatNumber(c.exposureUs) +
                                       " us (free run), using " + formatNumber(rateHz) + " Hz");
      c.frameRateHz = rateHz;
    }
  }
}

// One camera of the rig against the rig's trigger (`cam`: the camera's block,
// camera. or cameras[i].).
void checkRigCamera(const RigTriggerConfig& t, CameraConfig& camera, Checker cam, bool rateOk) {
  const bool triggered = t.backend != TriggerBackend::kNone;
  const std::string backend(triggerBackendName(t.backend));
  // The rig's trigger drives the camera: negotiate the camera's trigger settings first,
  // so that the camera's own checks see the triggered mode.
  if (triggered && !camera.trigger.enabled) {
    cam.section("trigger").adjusted("mode", "off, but rig.trigger.backend " + backend +
                                                " triggers the camera, using on");
    camera.trigger.enabled = true;
  }
  // Without a trigger output the rig's default (triggered camera) would wait forever; a
  // mode written in the file is kept (an external trigger may drive the camera).
  Checker camTrigger = cam.section("trigger");
  if (!triggered && camera.trigger.enabled && !camTrigger.fromFile("mode")) {
    camTrigger.adjusted("mode", "on by default, but rig.trigger.backend is none, using off (free run); "
                                "write mode: on for an external trigger");
    camera.trigger.enabled = false;
  }
  if (triggered && rateOk && camera.frameRateHz != t.rateHz) {
    cam.adjusted("frame_rate_hz", formatNumber(camera.frameRateHz) + " Hz, but the trigger fires at " +
                                      formatNumber(t.rateHz) + " Hz (rig.trigger.rate_hz), using " +
                                      formatNumber(t.rateHz) + " Hz");
    camera.frameRateHz = t.rateHz;
  }
  checkCamera(camera, cam);
  if (triggered && rateOk && camera.exposureUs >= 1 && camera.exposureUs <= 10'000'000) {
    const double periodUs = 1e6 / t.rateHz;
    if (camera.exposureUs >= periodUs)
      cam.invalid("exposure_us", formatNumber(camera.exposureUs) + " us does not fit in the trigger period at " +
                                     formatNumber(t.rateHz) + " Hz (" + formatRounded(periodUs) +
                                     " us); shorten it or lower rig.trigger.rate_hz");
  }
}

void checkRig(RigConfig& c, Checker rig) {
  RigTriggerConfig& t = c.trigger;
  Checker tk = rig.section("trigger");
  const bool rateOk = tk.inRange("rate_hz", t.rateHz, 0.1, 1000.0);
  if (c.cameras.empty()) {
    checkRigCamera(t, c.camera, rig.section("camera"), rateOk);
  } else {
    // Each camera of the list (the shared `camera:` block is only their defaults).
    std::vector<std::string> ids;
    for (size_t i = 0; i < c.cameras.size(); ++i) {
      const std::string key = "cameras[" + std::to_string(i) + "]";
      Checker cam = rig.section(key);
      checkRigCamera(t, c.cameras[i], cam, rateOk);
      const std::string& id = c.cameras[i].deviceId;
      if (id.empty())
        cam.invalid("device_id", "is empty; each camera of a multi-camera rig is named by its device ID");
      else if (std::find(ids.begin(), ids.end(), id) != ids.end())
        cam.invalid("device_id", id + " is listed twice; each camera once");
      ids.push_back(id);
    }
  }

  if (t.backend == TriggerBackend::kGpiod && t.chip.empty())
    tk.invalid("chip", "is empty; the gpiod backend needs a chip such as /dev/gpiochip0");
  const bool lineOk = tk.inRange("line", t.line, 0, kMaxGpioLine);
  if (tk.inRange("pulse_width_us", t.pulseWidthUs, 1.0, 10'000'000.0) && rateOk) {
    const double periodUs = 1e6 / t.rateHz;
    if (t.pulseWidthUs >= periodUs) {
      const double halfUs = std::max(1.0, std::round(periodUs / 2.0));
      tk.adjusted("pulse_width_us", formatNumber(t.pulseWidthUs) + " us exceeds the trigger period at " +
                                        formatNumber(t.rateHz) + " Hz (" + formatRounded(periodUs) +
                                        " us), using " + formatNumber(halfUs) + " us");
      t.pulseWidthUs = halfUs;
    }
  }
  if (t.strobeLine) {
    if (tk.inRange("strobe_line", *t.strobeLine, 0, kMaxGpioLine) && lineOk && *t.strobeLine == t.line)
      tk.invalid("strobe_line", std::to_string(*t.strobeLine) +
                                    " is the trigger's output line (rig.trigger.line); the strobe needs its own");
  }
  // One strobe line is one camera's ExposureActive: on a rig of several, which
  // one must be said, or its pulses would be given to every camera's frames.
  std::vector<std::string> listed;
  for (const auto& cam : c.cameras) listed.push_back(cam.deviceId);
  std::string names;
  for (const auto& id : listed) names += (names.empty() ? "" : ", ") + id;
  if (!t.strobeCamera.empty() && !t.strobeLine) {
    tk.invalid("strobe_camera", t.strobeCamera + " is named but strobe_line is not set");
  } else if (t.strobeLine && c.cameras.size() > 1 && t.strobeCamera.empty()) {
    tk.invalid("strobe_camera", "is empty; the strobe line reads one camera's exposure-active output: name the "
                                "camera wired to it (one of " + names + ")");
  } else if (!t.strobeCamera.empty() && !c.cameras.empty() &&
             std::find(listed.begin(), listed.end(), t.strobeCamera) == listed.end()) {
    tk.invalid("strobe_camera", t.strobeCamera + " is not a camera of the rig (cameras: " + names + ")");
  } else if (!t.strobeCamera.empty() && c.cameras.empty() && !c.camera.deviceId.empty() &&
             t.strobeCamera != c.camera.deviceId) {
    tk.invalid("strobe_camera", t.strobeCamera + " is not the rig's camera (" + c.camera.deviceId + ")");
  }
  Checker mk = rig.section("marker");
  mk.shared(validators::markerSize(c.marker.sizeM));
  mk.inRange("id", c.marker.id, 0, 255);

  Checker ok = rig.section("output");
  if (c.output.directory.empty()) ok.invalid("directory", "is empty; name the folder where sessions go");
  ok.inRange("png_compression", c.output.pngCompression, 0, 9);
}

void checkModel(ModelConfig& c, Checker ck) {
  ck.inRange("edge_directions", c.edgeDirections, 8, 1024);
  ck.inRange("profile_half_length_px", c.profileHalfLengthPx, 2.0, 200.0);
  // Base names and repeats are dropped (Adjusted); unknown names stay (the result is Invalid).
  const auto& known = knownEffectNames();
  const auto& base = baseEffectNames();
  auto contains = [](const std::vector<std::string>& v, const std::string& x) {
    return std::find(v.begin(), v.end(), x) != v.end();
  };
  std::vector<std::string> kept;
  for (size_t i = 0; i < c.effects.size(); ++i) {
    const std::string& e = c.effects[i];
    if (contains(base, e)) {
      ck.adjusted("effects", e + " is part of the base model (always on), dropped from the list");
    } else if (!contains(known, e)) {
      std::string text = config_detail::quoteYaml(e) + " is not an effect; known: " + config_detail::joinNames(known);
      if (auto near = config_detail::closestMatch(e, known)) text += " (did you mean " + *near + "?)";
      ck.invalid("effects[" + std::to_string(i) + "]", std::move(text));
      kept.push_back(e);
    } else if (contains(kept, e)) {
      ck.adjusted("effects", e + " is listed twice, keeping one");
    } else {
      kept.push_back(e);
    }
  }
  c.effects = std::move(kept);
}

}  // namespace

std::string_view validationStateName(ValidationState s) {
  switch (s) {
    case ValidationState::kValid: return "valid";
    case ValidationState::kAdjusted: return "adjusted";
    case ValidationState::kInvalid: return "invalid";
  }
  return "?";
}

std::string ValidationMessage::toString() const {
  std::string out;
  if (!source.empty()) out += source + (line > 0 ? " line " + std::to_string(line) : std::string()) + ": ";
  out += keyPath + ": " + text;
  return out;
}

void ValidationResult::add(ValidationMessage message) {
  state = std::max(state, message.kind);
  messages.push_back(std::move(message));
}

Status ValidationResult::toStatus() const {
  if (usable()) return Status::ok();
  std::string all;
  for (const auto& m : messages) {
    if (m.kind != ValidationState::kInvalid) continue;
    if (!all.empty()) all += "\n";
    all += m.toString();
  }
  return invalidArgument(all);
}

ValidationResult validate(CameraConfig& config) {
  ValidationResult r;
  checkCamera(config, Checker(r, "camera.", "", config.origin));
  return r;
}

ValidationResult validate(RigConfig& config) {
  ValidationResult r;
  checkRig(config, Checker(r, "rig.", "", config.origin));
  std::vector<std::pair<std::string, const CameraConfig*>> cameras;
  if (config.cameras.empty()) cameras.emplace_back("camera", &config.camera);
  for (size_t i = 0; i < config.cameras.size(); ++i)
    cameras.emplace_back("cameras[" + std::to_string(i) + "]", &config.cameras[i]);
  for (const auto& [key, camera] : cameras) {
    const std::string& device = camera->deviceId;
    if (config.trigger.backend == TriggerBackend::kSim && camera->trigger.enabled && !device.empty() &&
        device.rfind("Blurmatch-SimCam-", 0) != 0) {
      ValidationMessage m;
      m.keyPath = "rig.trigger.backend";
      m.text = "sim fires only blurmatch's simulated camera (Blurmatch-SimCam-...), and " + key + ".device_id is " +
               device + ": its triggers would never be answered; use backend gpiod with the line wired to the camera";
      m.source = config.origin.name;
      m.line = config.origin.lineOf("trigger.backend");
      r.warnings.push_back(m);
    }
  }
  return r;
}

ValidationResult validate(ModelConfig& config) {
  ValidationResult r;
  checkModel(config, Checker(r, "model.", "", config.origin));
  return r;
}

}  // namespace blurmatch

// Writing the configuration documents back as YAML (every key, loadable again).
#include <sstream>

#include "config/config.h"
#include "config/config_text.h"

namespace blurmatch {
namespace {

using config_detail::formatNumber;
using config_detail::quoteYaml;

void writeCamera(std::ostringstream& out, const CameraConfig& c, const std::string& indent) {
  out << indent << "device_id: " << quoteYaml(c.deviceId) << "\n";
  out << indent << "pixel_format: " << pixelFormatName(c.pixelFormat) << "\n";
  out << indent << "width: " << c.width << "\n";
  out << indent << "height: " << c.height << "\n";
  out << indent << "offset_x: " << c.offsetX << "\n";
  out << indent << "offset_y: " << c.offsetY << "\n";
  out << indent << "exposure_us: " << formatNumber(c.exposureUs) << "\n";
  out << indent << "gain_db: " << formatNumber(c.gainDb) << "\n";
  out << indent << "frame_rate_hz: " << formatNumber(c.frameRateHz) << "\n";
  out << indent << "packet_size: " << c.packetSize << "\n";
  out << indent << "calibration: " << quoteYaml(c.calibration) << "\n";
  out << indent << "trigger:\n";
  out << indent << "  mode: " << (c.trigger.enabled ? "on" : "off") << "\n";
  out << indent << "  source: " << quoteYaml(c.trigger.source) << "\n";
  out << indent << "  activation: " << triggerActivationName(c.trigger.activation) << "\n";
}

}  // namespace

std::string toYaml(const CameraConfig& config) {
  std::ostringstream out;
  writeCamera(out, config, "");
  return out.str();
}

std::string toYaml(const RigConfig& c) {
  std::ostringstream out;
  out << "camera:\n";
  writeCamera(out, c.camera, "  ");
  if (!c.cameras.empty()) {
    // Each camera of a multi-camera rig in full (what it runs with).
    out << "cameras:\n";
    for (const CameraConfig& each : c.cameras) {
      std::ostringstream one;
      writeCamera(one, each, "    ");
      out << "  - " << one.str().substr(4);
    }
  }
  out << "trigger:\n";
  out << "  backend: " << triggerBackendName(c.trigger.backend) << "\n";
  out << "  chip: " << quoteYaml(c.trigger.chip) << "\n";
  out << "  line: " << c.trigger.line << "\n";
  out << "  rate_hz: " << formatNumber(c.trigger.rateHz) << "\n";
  out << "  pulse_width_us: " << formatNumber(c.trigger.pulseWidthUs) << "\n";
  out << "  strobe_line: " << (c.trigger.strobeLine ? std::to_string(*c.trigger.strobeLine) : "~") << "\n";
  out << "  strobe_camera: " << quoteYaml(c.trigger.strobeCamera) << "\n";
  out << "marker:\n";
  out << "  size_m: " << formatNumber(c.marker.sizeM) << "\n";
  out << "  id: " << c.marker.id << "\n";
  out << "output:\n";
  out << "  directory: " << quoteYaml(c.output.directory) << "\n";
  out << "  png_compression: " << c.output.pngCompression << "\n";
  return out.str();
}

std::string toYaml(const ModelConfig& c) {
  std::ostringstream out;
  out << "psf_family: " << psfFamilyName(c.psfFamily) << "\n";
  out << "edge_directions: " << c.edgeDirections << "\n";
  out << "profile_half_length_px: " << formatNumber(c.profileHalfLengthPx) << "\n";
  out << "effects: [";
  for (size_t i = 0; i < c.effects.size(); ++i) out << (i ? ", " : "") << quoteYaml(c.effects[i]);
  out << "]\n";
  out << "motion: " << motionModelName(c.motion) << "\n";
  return out.str();
}

}  // namespace blurmatch

#include "apps/sim_rig.h"

#include <unistd.h>

#include <iomanip>
#include <ostream>
#include <sstream>

#include <opencv2/core.hpp>

#include "apps/verb.h"
#include "config/files.h"
#include "config/limits.h"
#include "hw_sim/camera/frame_source.h"

namespace blurmatch::app {
namespace fs = std::filesystem;

Expected<hwsim::Scene> loadSceneOrDefault(const std::string& path) {
  if (path.empty()) return hwsim::parseScene(std::string(hwsim::defaultSceneYaml()), "default scene");
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
  return hwsim::parseScene(text, path);
}

namespace {

// An OpenCV calibration file for the scene's camera: what a lab would have from
// cv::calibrateCamera, named by the rig file.
Status writeCalibration(const hwsim::Scene& scene, const fs::path& path) {
  try {
    cv::FileStorage out(path.string(), cv::FileStorage::WRITE);
    if (!out.isOpened()) return ioError(path.string() + ": cannot write");
    const auto& c = scene.camera;
    out << "image_width" << c.width << "image_height" << c.height;
    out << "camera_matrix" << (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    out << "distortion_coefficients" << cv::Mat(1, 5, CV_64F, const_cast<double*>(c.distortion.data())).clone();
  } catch (const cv::Exception& e) {
    return ioError(path.string() + ": " + e.what());
  }
  return Status::ok();
}

std::string rigYaml(const std::string& deviceId, const hwsim::Scene& scene, double rateHz) {
  return "# Written by blurmatch: the simulated rig.\n"
         "camera:\n"
         "  device_id: " + deviceId + "\n"
         "  calibration: calibration.yaml\n"
         "  width: " + std::to_string(scene.camera.width) + "\n"
         "  height: " + std::to_string(scene.camera.height) + "\n"
         "  exposure_us: " + formatNumber(scene.frames.front().exposureUs) + "\n"
         "  frame_rate_hz: " + formatNumber(rateHz) + "\n"
         "  trigger:\n"
         "    mode: on\n"
         "    source: Line1\n"
         "trigger:\n"
         "  backend: sim\n"
         "  rate_hz: " + formatNumber(rateHz) + "\n"
         "  pulse_width_us: 100\n"
         "marker:\n"
         "  size_m: " + formatNumber(scene.marker.sizeM) + "\n"
         "  id: " + std::to_string(scene.marker.id) + "\n";
}

}  // namespace

Expected<SimRig> startSimRig(const hwsim::Scene& scene, const fs::path& rigDir, double rateHz,
                             const std::string& serial, std::ostream& log,
                             const std::vector<std::string>& addresses) {
  std::string address, why;
  for (const auto& a : addresses) {
    Status s = hwsim::checkServableAddress(a);
    if (s) {
      address = a;
      break;
    }
    why += (why.empty() ? "" : "; ") + s.message();
  }
  if (address.empty()) return unavailable("the simulated camera has no loopback address to serve on (" + why + ")");
  BM_ASSIGN_OR_RETURN(auto source, hwsim::SceneFrameSource::create(scene, true));
  hwsim::SimCameraOptions options;
  options.address = address;
  // The process id in the serial: two simulated rigs at once (two `run --sim`,
  // or a demo beside one) must not find each other's camera by its device id.
  options.serial = serial + "-" + std::to_string(::getpid());
  log << "  serving Blurmatch-SimCam-" << options.serial << " on " << address << " (rendering the scene's "
      << scene.frames.size() << " frames first)\n"
      << std::flush;
  SimRig rig;
  auto camera = hwsim::SimCamera::start(std::move(source), options);
  if (!camera) return unavailable("the simulated camera cannot start on " + address + ": " + camera.status().message());
  rig.camera = std::move(*camera);
  BM_RETURN_IF_ERROR(rig.camera->cache().prerender({scene.frames.front().exposureUs}));
  std::error_code ec;
  fs::create_directories(rigDir, ec);
  if (ec) return ioError(rigDir.string() + ": cannot create the folder: " + ec.message());
  BM_RETURN_IF_ERROR(writeCalibration(scene, rigDir / "calibration.yaml"));
  rig.rigFile = rigDir / "rig.yaml";
  BM_RETURN_IF_ERROR(writeFileAtomic(rig.rigFile, rigYaml(rig.camera->deviceId(), scene, rateHz)));
  return rig;
}

}  // namespace blurmatch::app

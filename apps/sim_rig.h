// The simulated rig for the command line (`blurmatch demo`, `blurmatch run --sim`):
// hw_sim's camera served over GigE Vision on a loopback address in this
// process, and the rig file (plus the OpenCV calibration file it names) that
// points `capture` at it with the simulated trigger line.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "config/status.h"
#include "hw_sim/camera/sim_camera.h"
#include "hw_sim/scene.h"

namespace blurmatch::app {

// The scene from a file, or the embedded default scene when `path` is empty.
Expected<hwsim::Scene> loadSceneOrDefault(const std::string& path);

struct SimRig {
  std::unique_ptr<hwsim::SimCamera> camera;
  std::filesystem::path rigFile;  // rigDir/rig.yaml, with rigDir/calibration.yaml
};

// Serves `scene` on the first of `addresses` that can be served (by default
// 127.0.0.2, then 127.0.0.1) as Blurmatch-SimCam-<serial>-<pid>, renders its frames at the
// scene's first exposure (this takes a while; said on `log`), and writes the
// rig file for it: the camera triggered on Line1 by the sim trigger at rateHz.
// Unavailable (with each address's reason) when no address can be served or
// the camera cannot start there.
Expected<SimRig> startSimRig(const hwsim::Scene& scene, const std::filesystem::path& rigDir, double rateHz,
                             const std::string& serial, std::ostream& log,
                             const std::vector<std::string>& addresses = {"127.0.0.2", "127.0.0.1"});

}  // namespace blurmatch::app

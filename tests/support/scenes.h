// Scenes and sessions several test files make the same way (header only:
// included by those tests alone).
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace blurmatch::test {

// A small scene: 320x240, marker 7 at 0.6 m, the first `frames` (1 to 4) of
// four mild blurs (r 0.8 to 2 px, l 0.5 to 2 px), with truth.
inline std::string smallScene(const std::string& name, int seed, int frames) {
  static constexpr const char* kFrames[] = {
      "  - {r_px: 1.0, l_px: 1.0, theta_rad: 0.3, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6], exposure_us: 8000}\n",
      "  - {r_px: 1.5, l_px: 0.5, theta_rad: 1.0, rvec: [3.1416, 0.1, 0], tvec: [0.01, 0, 0.6], exposure_us: 8000}\n",
      "  - {r_px: 2.0, l_px: 2.0, theta_rad: 2.0, rvec: [3.1416, 0, 0.1], tvec: [0, 0.01, 0.65], exposure_us: 8000}\n",
      "  - {r_px: 0.8, l_px: 1.5, theta_rad: 0.7, rvec: [3.0, 0.1, 0.1], tvec: [-0.01, 0, 0.6], exposure_us: 8000}\n",
  };
  std::string yaml = "name: " + name + "\nseed: " + std::to_string(seed) +
                     "\ncamera: {width: 320, height: 240, fx: 400.0, fy: 400.0, cx: 159.5, cy: 119.5, bit_depth: 8}\n"
                     "marker: {size_m: 0.10, id: 7}\n"
                     "frames:\n";
  for (int i = 0; i < frames && i < 4; ++i) yaml += kFrames[i];
  return yaml;
}

// `sceneYaml` written to `sceneFile` and simulated into `session` (the suites'
// one session, copied by each test that changes it); asserts it succeeded.
inline void simulateSession(const std::filesystem::path& sceneFile, const std::string& sceneYaml,
                            const std::filesystem::path& session) {
  writeText(sceneFile, sceneYaml);
  auto r = runBlurmatch({"simulate", "--scene", sceneFile.string(), "--out", session.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
}

// The model loop's scene (tests/integration/test_model_loop.cpp): 640x480, 8
// frames, r 0.5 to 3 px, l 0 to 3 px, over the frame, with `effects` hidden in
// it (a flow mapping, "{}" for none); `distortion` the camera's (none: no key).
inline std::string modelLoopScene(const std::string& name, const std::string& effects,
                                  const std::string& distortion = "") {
  return "name: " + name + R"(
seed: 4242
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, )" +
         (distortion.empty() ? std::string() : "distortion: " + distortion + ", ") + R"(bit_depth: 8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: )" + effects + R"(
frames:
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0, rvec: [3.1416, 0, 0.1], tvec: [-0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 1.5, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [0.07, 0.05, 0.66], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [-0.07, 0.05, 0.64], exposure_us: 8000}
  - {r_px: 0.5, l_px: 1.5, theta_rad: 0.3, rvec: [3.1416, 0, 0.0], tvec: [0.0, 0.0, 0.60], exposure_us: 8000}
  - {r_px: 3.0, l_px: 2.5, theta_rad: 2.6, rvec: [2.9, 0.2, 1.0], tvec: [0.04, 0.02, 0.70], exposure_us: 8000}
  - {r_px: 1.2, l_px: 3.0, theta_rad: 0.9, rvec: [3.0, -0.3, -0.4], tvec: [-0.04, -0.02, 0.62], exposure_us: 8000}
  - {r_px: 2.2, l_px: 1.2, theta_rad: 1.7, rvec: [3.05, 0.15, 0.2], tvec: [0.02, -0.04, 0.68], exposure_us: 8000}
)";
}

// Three frames of 640x480 with a charge-mixing effect `effects` (a flow
// mapping): the plugin tests' scene (test_plugin_out_of_tree.cpp, test_batch_plugin.cpp).
inline std::string crosstalkScene(const std::string& name, const std::string& effects) {
  return "name: " + name + R"(
seed: 4100
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5, bit_depth: 8}
marker: {size_m: 0.10, id: 7}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
effects: )" + effects + R"(
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.0, 0.2, 0.3], tvec: [0.07, -0.05, 0.65], exposure_us: 8000}
  - {r_px: 2.0, l_px: 2.0, theta_rad: 1.2, rvec: [3.1, -0.2, 0.0], tvec: [-0.05, 0.04, 0.62], exposure_us: 8000}
  - {r_px: 2.5, l_px: 0.5, theta_rad: 2.0, rvec: [3.0, 0.1, 0.6], tvec: [0.0, 0.0, 0.66], exposure_us: 8000}
)";
}

}  // namespace blurmatch::test

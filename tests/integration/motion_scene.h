// The hw_sim scene of a marker sliding across the view, each frame at its own
// exposure, for the tests of `diagnose --motion exposure` (test_diagnose_motion.cpp,
// and through the simulated camera, test_camera_stream.cpp).
#pragma once

#include <string>

namespace blurmatch::test {

// A marker sliding at 0.5 m/s across a 320x240 view at 0.5 m (about 400 px/s,
// so l = 0.6 .. 2.6 px over the exposures), defocus fixed, sensor noise on;
// the paper stays below full well at the longest effective exposure (17 ms).
inline std::string slidingMarkerScene(const std::string& name, const std::string& effects) {
  return "name: " + name + R"(
seed: 77
camera: {width: 320, height: 240, fx: 400.0, fy: 400.0, cx: 159.5, cy: 119.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 21, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 3500, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
timing: {frame_period_us: 40000}
effects: )" + effects + R"(
trajectory:
  kind: linear
  frame_count: 6
  exposure_us: [3000, 5000, 7000, 9000, 11000, 13000]
  tvec0: [-0.05, 0.01, 0.5]
  velocity_mps: [0.5, -0.1, 0.0]
  rvec0: [3.0, 0.25, 0.2]
  angular_velocity_radps: [0.0, 0.0, 0.0]
  defocus_r_px: 1.2
)";
}

}  // namespace blurmatch::test

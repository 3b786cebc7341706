// What the batch tests share: a scene of one small frame (the items are many,
// each quick; diagnose still has pixels enough to name a response curve) and
// a JSON file reader.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace blurmatch::test {

inline std::string tinyBatchScene(const std::string& name) {
  return "name: " + name + R"(
seed: 4242
camera: {width: 320, height: 240, fx: 500.0, fy: 500.0, cx: 159.5, cy: 119.5, distortion: [0, 0, 0, 0, 0], bit_depth: 8}
marker: {size_m: 0.10, id: 93, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
timing: {start_ns: 1765000000000000000, frame_period_us: 33333}
frames:
  - {r_px: 1.5, l_px: 1.0, theta_rad: 0.6, rvec: [3.39, 0.15, 0.1], tvec: [0.004, -0.002, 0.50], exposure_us: 8000}
)";
}

inline nlohmann::json readJson(const std::filesystem::path& p) { return nlohmann::json::parse(readText(p)); }

// A summary as both engines must give it: every field but each item's time.
inline nlohmann::json withoutTimings(nlohmann::json summary) {
  for (auto& r : summary["rows"]) r.erase("seconds");
  return summary;
}

}  // namespace blurmatch::test

#include "bench/estimation_bench_support.h"

#include <algorithm>
#include <cstdio>
#include <numbers>
#include <sstream>

#include "hw_sim/scene.h"
#include "hw_sim/simulate.h"

namespace blurmatch::bench {

std::string fig6SceneYaml(int every) {
  std::ostringstream y;
  y << "name: fig6\nseed: 6061\n"
    << "camera: {width: 1024, height: 768, fx: 1100.0, fy: 1100.0, cx: 511.5, cy: 383.5, distortion: [0, 0, 0, 0, 0], "
       "bit_depth: 8}\n"
    << "marker: {size_m: 0.10, id: 93, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}\n"
    << "illumination: {paper_electrons: 6000, reference_exposure_us: 8000}\n"
    << "noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}\n"
    << "frames:\n";
  y.precision(17);
  int index = 0;
  for (int ir = 1; ir <= 9; ++ir)
    for (int il = 0; il <= 9; ++il)
      for (int k = 0; k < 8; ++k)
        if (index++ % std::max(1, every) == 0)
          y << "  - {r_px: " << 0.5 * ir << ", l_px: " << 0.5 * il << ", theta_rad: " << k * std::numbers::pi / 8
          << ", rvec: [3.2616, -0.08, 0.3], tvec: [0.01, -0.005, 0.6875], exposure_us: 8000}\n";
  return y.str();
}

Status ensureSession(const std::string& yaml, const std::filesystem::path& dir, int jobs) {
  if (std::filesystem::exists(dir / "session.json")) return Status::ok();
  BM_ASSIGN_OR_RETURN(hwsim::Scene scene, hwsim::parseScene(yaml, dir.string() + " (generated scene)"));
  hwsim::SimulateOptions options;
  options.overwrite = true;
  options.jobs = jobs;
  options.noise = true;
  options.progress = [](int done, int total) {
    if (done % 20 == 0 || done == total) std::fprintf(stderr, "\rrendering %d/%d", done, total);
  };
  std::fprintf(stderr, "rendering %zu frames into %s (cached for later runs)\n", scene.frames.size(), dir.c_str());
  BM_RETURN_IF_ERROR(hwsim::writeSimulatedSession(scene, dir, options));
  std::fprintf(stderr, "\n");
  return Status::ok();
}

}  // namespace blurmatch::bench

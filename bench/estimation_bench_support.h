// Helpers shared by the estimation benchmarks (bench_fig6, bench_fig5, bench_estimation_timing):
// thread CPU time, order statistics, and a cached hw_sim session rendered once.
#pragma once

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include "config/status.h"

namespace blurmatch::bench {

// This thread's CPU time in microseconds (CLOCK_THREAD_CPUTIME_ID): the machine
// is shared, so wall time would count other people's builds.
inline double threadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}

// The q-quantile (0..1) by linear interpolation; NaN for an empty set.
inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}
inline double median(std::vector<double> v) { return quantile(std::move(v), 0.5); }

// Renders the scene `yaml` into `dir` with hw_sim (noise on, `jobs` frames in
// parallel) unless dir/session.json already exists. Returns the error of the
// scene parser or the session writer.
Status ensureSession(const std::string& yaml, const std::filesystem::path& dir, int jobs);

// The Fig. 6 grid scene: r 0.5..4.5 step 0.5, l 0..4.5 step 0.5, theta k pi/8
// (k = 0..7), 1024x768, f = 1100 px, a 0.10 m marker (ID 93) at 0.6875 m (160 px),
// slightly tilted, noise on, seed 6061. Frame index = ((ir - 1) * 10 + il) * 8 + k.
std::string fig6SceneYaml(int every = 1);  // every: only every N-th frame of the grid

// Smallest difference of two directions modulo pi (rad).
inline double thetaError(double a, double b) {
  double d = std::fmod(std::abs(a - b), 3.14159265358979323846);
  return std::min(d, 3.14159265358979323846 - d);
}

}  // namespace blurmatch::bench

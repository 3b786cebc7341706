// hw_sim render speed: one 640x480 frame, one core (the renderer has no threads).
//   build-<you>/bin/bench_hwsim --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <string>

#include "hw_sim/renderer.h"
#include "hw_sim/scene.h"
#include "hw_sim/sensor.h"
#include "hw_sim/simulate.h"

namespace {

using namespace blurmatch::hwsim;

// The default scene's geometry: 0.10 m marker at 0.60 m, f = 800 px (body 133 px).
void renderOnce(benchmark::State& state, double r, double l, double theta, bool withSensor) {
  PinholeCamera cam;
  cam.width = 640, cam.height = 480, cam.fx = cam.fy = 800, cam.cx = 319.5, cam.cy = 239.5;
  MarkerLook look;
  look.id = 7;
  look.sizeM = 0.10;
  OpticalFrame f;
  f.rvec = {3.0, 0.2, 0.1};  // facing the camera, slightly tilted
  f.tvec = {0.01, 0.0, 0.60};
  f.psf = {r, l, theta, 0.0};
  SensorModel sensor;
  for (auto _ : state) {
    auto img = renderOptical(cam, look, f);
    if (!img) state.SkipWithError(img.status().message().c_str());
    if (withSensor) {
      cv::Mat e = meanElectrons(*img, 7000, {});
      cv::Mat out = readOut(e, sensor, {}, 1);
      benchmark::DoNotOptimize(out.data);
    }
    benchmark::DoNotOptimize(img->data);
  }
}

void BM_Render640x480_Sharp(benchmark::State& s) { renderOnce(s, 0.0, 0.0, 0.0, false); }
void BM_Render640x480_r0_5(benchmark::State& s) { renderOnce(s, 0.5, 0.0, 0.0, false); }
void BM_Render640x480_r3_l3(benchmark::State& s) { renderOnce(s, 3.0, 3.0, 0.7, false); }
void BM_Render640x480_r1_l5(benchmark::State& s) { renderOnce(s, 1.0, 5.0, 2.0, false); }
void BM_Frame640x480_r3_l3_WithNoise(benchmark::State& s) { renderOnce(s, 3.0, 3.0, 0.7, true); }

// A whole frame of config/scenes/colour.yaml's camera (1024x768, f = 1250 px,
// body 208 px; its frame 3: r = 2, l = 1.5), monochrome and BayerRG8 with
// chromatic aberration (three channels rendered) and white balance.
void frameOnce(benchmark::State& state, bool colour) {
  const std::string text =
      std::string("camera: {width: 1024, height: 768, fx: 1250") + (colour ? ", pixel_format: BayerRG8" : "") +
      "}\nmarker: {size_m: 0.10, id: 7}\n" +
      (colour ? "illumination: {paper_electrons: 6000, colour: [1.15, 1.0, 0.7]}\neffects: {chromatic_aberration: "
                "{axial_px: [0.6, -0.4], lateral: [0.0004, -0.0003]}, white_balance: {gains: [0.87, 1.43]}}\n"
              : "illumination: {paper_electrons: 6000}\n") +
      "frames:\n  - {r_px: 2.0, l_px: 1.5, theta_rad: 0.3927, rvec: [3.0, -0.25, 0.1], tvec: [0.06, -0.03, 0.60]}\n";
  auto scene = parseScene(text, "bench");
  if (!scene) {
    state.SkipWithError(scene.status().message().c_str());
    return;
  }
  for (auto _ : state) {
    auto img = renderFrameImage(*scene, scene->frames[0], true);
    if (!img) state.SkipWithError(img.status().message().c_str());
    benchmark::DoNotOptimize(img->data);
  }
}

void BM_Frame1024x768_Mono8(benchmark::State& s) { frameOnce(s, false); }
void BM_Frame1024x768_BayerRG8_Aberrated(benchmark::State& s) { frameOnce(s, true); }

BENCHMARK(BM_Frame1024x768_Mono8)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Frame1024x768_BayerRG8_Aberrated)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render640x480_Sharp)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render640x480_r0_5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render640x480_r3_l3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Render640x480_r1_l5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Frame640x480_r3_l3_WithNoise)->Unit(benchmark::kMillisecond);

}  // namespace

// main(): bench/benchmark_main.cpp.

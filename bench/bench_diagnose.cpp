// The speed of `blurmatch diagnose`: a 100-frame 640x480 hw_sim session (hidden
// response curve), the whole diagnosis (estimates, base fit, every candidate)
// and the model fit alone. Rendering the session is set-up, not timed.
//
//   bench_diagnose --benchmark_min_time=1x   (one iteration each; frames via BM_DIAG_FRAMES, default 100)
#include <cstdlib>
#include <numbers>

#include <benchmark/benchmark.h>

#include "estimation/diagnose/diagnose.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"

namespace {

using namespace blurmatch;

const estimation::diagnose::InputSession& session() {
  static const estimation::diagnose::InputSession s = [] {
    const int frames = std::getenv("BM_DIAG_FRAMES") ? std::atoi(std::getenv("BM_DIAG_FRAMES")) : 100;
    hwsim::PinholeCamera cam;
    cam.width = 640, cam.height = 480, cam.fx = cam.fy = 1000, cam.cx = 319.5, cam.cy = 239.5;
    hwsim::MarkerLook look;
    look.id = 93;
    estimation::diagnose::InputSession in;
    in.camera = {cam.fx, cam.fy, cam.cx, cam.cy, {}};
    in.width = 640, in.height = 480, in.bitDepth = 8, in.markerSizeM = 0.1, in.markerId = 93;
    for (int i = 0; i < frames; ++i) {
      const double a = 0.37 * i;
      hwsim::OpticalFrame of;
      of.rvec = {std::numbers::pi + 0.25 * std::cos(a), 0.25 * std::sin(1.3 * a), 0.5 * std::sin(0.7 * a)};
      of.tvec = {0.01 * std::cos(a), 0.008 * std::sin(a), 0.5 + 0.02 * std::sin(0.5 * a)};
      of.psf.rPx = 1.0 + 1.5 * (0.5 + 0.5 * std::sin(1.1 * a));
      of.psf.lPx = 0.3 + 1.5 * (0.5 + 0.5 * std::cos(0.9 * a));
      of.psf.thetaRad = std::fmod(0.8 * i, std::numbers::pi);
      auto optical = hwsim::renderOptical(cam, look, of);
      if (!optical) continue;
      hwsim::SensorEffects se;
      se.responseGamma = 2.2;
      const cv::Mat e = hwsim::meanElectrons(*optical, 6000 / look.paperAlbedo, se);
      in.frames.push_back({i, hwsim::readOut(e, hwsim::SensorModel{}, se, 1000 + i), 8000, 0});
    }
    return in;
  }();
  return s;
}

void BM_DiagnoseWhole(benchmark::State& state) {
  const auto& s = session();
  for (auto _ : state) {
    auto r = estimation::diagnose::diagnoseSession(s, {});
    if (!r) state.SkipWithError(r.status().toString().c_str());
    else {
      state.counters["estimate_s"] = r->estimateSeconds;
      state.counters["fit_s"] = r->fitSeconds;
      state.counters["candidates_s"] = r->candidatesSeconds;
      state.counters["pixels"] = static_cast<double>(r->fit.residualCount);
      state.counters["chi2_dof"] = r->fit.chi2Dof;
    }
  }
  state.counters["frames"] = static_cast<double>(s.frames.size());
}
BENCHMARK(BM_DiagnoseWhole)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

void BM_DiagnoseModelOnly(benchmark::State& state) {
  const auto& s = session();
  estimation::diagnose::DiagnoseOptions opt;
  opt.candidates = false;
  opt.addedEffects = {"response_curve"};
  for (auto _ : state) {
    auto r = estimation::diagnose::diagnoseSession(s, opt);
    if (!r) state.SkipWithError(r.status().toString().c_str());
    else state.counters["chi2_dof"] = r->fit.chi2Dof;
  }
}
BENCHMARK(BM_DiagnoseModelOnly)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

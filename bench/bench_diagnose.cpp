// The speed of `blurmatch diagnose`: a 100-frame 640x480 hw_sim session (hidden
// response curve), the whole diagnosis (estimates, base fit, every candidate)
// and the model fit alone. Rendering the session is set-up, not timed. Counters:
// each stage's wall time, and cpu_s, the CPU time of every thread (over the
// wall time: the cores kept busy).
//
//   bench_diagnose --benchmark_min_time=1x   (one iteration each; frames via BM_DIAG_FRAMES, default 100)
//   BM_DIAG_CACHE=DIR bench_diagnose ...     (the rendered frames kept in DIR as PNG, read from there
//                                             next time: the render takes about a minute)
//
// BM_PixelResidual / BM_PixelJacobian: one thread, the base model on the first
// frame's fitted pixels at the true pose and PSF, per pixel (items/s): the
// prediction in double (a residual) and with its derivatives (a Jacobian row,
// ForwardModel::predictWithDerivatives), the costs every fit multiplies.
#include <cstdlib>
#include <filesystem>
#include <numbers>

#include <benchmark/benchmark.h>
#include <opencv2/imgcodecs.hpp>

#include "estimation/diagnose/diagnose.h"
#include "estimation/estimator.h"
#include "estimation/model/forward_model.h"
#include "estimation/model/pixel_selection.h"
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
    const char* cache = std::getenv("BM_DIAG_CACHE");
    if (cache) std::filesystem::create_directories(cache);
    for (int i = 0; i < frames; ++i) {
      const std::string cached = cache ? std::string(cache) + "/frame_" + std::to_string(i) + ".png" : "";
      if (cache && std::filesystem::exists(cached)) {
        in.frames.push_back({i, cv::imread(cached, cv::IMREAD_UNCHANGED), 8000, 0});
        continue;
      }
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
      if (!se.effects.set("response_curve", {2.2}).isOk()) std::abort();
      const cv::Mat e = hwsim::meanElectrons(*optical, 6000 / look.paperAlbedo, se);
      in.frames.push_back({i, hwsim::readOut(e, hwsim::SensorModel{}, se, 1000 + i), 8000, 0});
      if (cache) cv::imwrite(cached, in.frames.back().image);
    }
    return in;
  }();
  return s;
}

void BM_DiagnoseWhole(benchmark::State& state) {
  const auto& s = session();
  for (auto _ : state) {
    const double cpu0 = estimation::diagnose::processCpuSeconds();
    auto r = estimation::diagnose::diagnoseSession(s, {});
    state.counters["cpu_s"] = estimation::diagnose::processCpuSeconds() - cpu0;  // over every thread: cpu_s / time is the cores kept busy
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

struct PixelSet {
  estimation::model::ForwardModel model;
  estimation::model::ModelCamera cam;
  std::vector<estimation::model::ModelPixel> pixels;
  std::vector<double> frame;
};

const PixelSet& pixelSet() {
  static const PixelSet p = [] {
    const auto& s = session();
    auto m = estimation::model::ForwardModel::create({});
    PixelSet x{std::move(*m), {}, {}, {}};
    x.cam.width = s.width, x.cam.height = s.height, x.cam.fx = s.camera.fx, x.cam.fy = s.camera.fy;
    x.cam.cx = s.camera.cx, x.cam.cy = s.camera.cy, x.cam.markerSizeM = s.markerSizeM, x.cam.markerId = s.markerId.value_or(93);
    // Frame 0 of the session: a = 0.
    const std::array<double, 6> pose{std::numbers::pi + 0.25, 0.0, 0.0, 0.01, 0.0, 0.5};
    const double r = 1.0 + 1.5 * 0.5, l = 0.3 + 1.5;
    x.pixels = estimation::model::selectPixels(s.frames.front().image, x.cam, pose, r + l).pixels;
    x.frame = {pose[0], pose[1], pose[2], pose[3], pose[4], pose[5], r, l, 0.0, 10.0, 200.0};
    return x;
  }();
  return p;
}

void BM_PixelResidual(benchmark::State& state) {
  const auto& p = pixelSet();
  const estimation::model::FrameContext fc;
  for (auto _ : state) {
    const auto st = p.model.prepare<double>(p.cam, fc, p.frame.data(), nullptr);
    double sum = 0;
    for (const auto& px : p.pixels) sum += p.model.predict(p.cam, st, px);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * p.pixels.size()));
  state.counters["pixels"] = static_cast<double>(p.pixels.size());
}
BENCHMARK(BM_PixelResidual)->Unit(benchmark::kMillisecond);

void BM_PixelJacobian(benchmark::State& state) {
  const auto& p = pixelSet();
  const estimation::model::FrameContext fc;
  std::vector<double> d(p.frame.size());
  for (auto _ : state) {
    estimation::model::ForwardModel::Linearization lin;
    if (!p.model.linearize(p.cam, fc, p.frame.data(), nullptr, lin)) state.SkipWithError("not linearizable");
    double sum = 0;
    for (const auto& px : p.pixels) sum += p.model.predictWithDerivatives(p.cam, lin, px, d.data(), nullptr) + d[0];
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * p.pixels.size()));
  // How the pixels divide: plateaus, band pixels beyond the PSF's reach (predicted as plateaus), the rest.
  estimation::model::ForwardModel::Linearization lin;
  if (p.model.linearize(p.cam, fc, p.frame.data(), nullptr, lin)) {
    int plateau = 0, beyond = 0;
    for (const auto& px : p.pixels) {
      bool bright = false;
      if (px.kind == estimation::model::PixelKind::kInk || px.kind == estimation::model::PixelKind::kPaper) ++plateau;
      else if (p.model.beyondPsf(p.cam, lin.valueState, px, bright)) ++beyond;
    }
    state.counters["plateau"] = plateau;
    state.counters["beyond_psf"] = beyond;
    state.counters["edge"] = static_cast<double>(p.pixels.size()) - plateau - beyond;
  }
}
BENCHMARK(BM_PixelJacobian)->Unit(benchmark::kMillisecond);

// The pixel selection of one frame (part of the estimates' time).
void BM_SelectPixels(benchmark::State& state) {
  const auto& p = pixelSet();
  const auto& s = session();
  const std::array<double, 6> pose{p.frame[0], p.frame[1], p.frame[2], p.frame[3], p.frame[4], p.frame[5]};
  for (auto _ : state) {
    auto px = estimation::model::selectPixels(s.frames.front().image, p.cam, pose, p.frame[6] + p.frame[7]);
    benchmark::DoNotOptimize(px.pixels.data());
  }
}
BENCHMARK(BM_SelectPixels)->Unit(benchmark::kMillisecond);

// The estimates of one frame (estimateFrame: detection, edges, PSF, corners, pose).
void BM_EstimateFrame(benchmark::State& state) {
  const auto& s = session();
  estimation::EstimatorOptions eo;
  eo.expectedId = s.markerId;
  eo.saturationLevel = 255;
  for (auto _ : state) {
    auto e = estimation::estimateFrame(s.frames.front().image, &s.camera, s.markerSizeM, eo);
    benchmark::DoNotOptimize(e.status.data());
  }
}
BENCHMARK(BM_EstimateFrame)->Unit(benchmark::kMillisecond);

// main(): bench/benchmark_main.cpp.

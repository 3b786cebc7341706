// The compositor's CPU path: the blur pass for a 300 x 300 px
// object with r + l = 8 px, and the whole frame's composite around it.
//
//   bench_render --benchmark_min_time=1
#include <numbers>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include "render/blur_kernel.h"
#include "render/compositor.h"
#include "render/cpu_compositor.h"
#include "render/prepared_object.h"

namespace blurmatch::render {
namespace {

// A frontal twin whose quiet zone is 300 px wide: 1.5 units * 0.1 m * 1000 px / 0.5 m.
const RenderCamera kCam{1024, 768, 1000.0, 1000.0, 511.5, 383.5, {}};
const MarkerPose kPose{{std::numbers::pi, 0, 0}, {-0.08, 0.0, 0.5}, 0.1};

PreparedObject prepared(const cv::Mat& kernel) {
  return *prepareObject(makeTwin(0, 0, 93), kCam, kPose, {20, 220}, kernel.rows / 2);
}

void BM_KernelBuild(benchmark::State& state, PsfKind kind) {
  for (auto _ : state) benchmark::DoNotOptimize(buildBlurKernel({kind, 3.0, 5.0, 0.4}));
}
BENCHMARK_CAPTURE(BM_KernelBuild, exact, PsfKind::kExact)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_KernelBuild, paper, PsfKind::kPaper)->Unit(benchmark::kMillisecond);

// The blur pass alone: the 300 x 300 object's layer (grown by R = 9) convolved with the kernel.
void BM_BlurPass300(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  const cv::Mat kernel = *buildBlurKernel({PsfKind::kExact, 3.0, 5.0, 0.4});
  const PreparedObject object = prepared(kernel);
  const cv::Mat layer = rasteriseLayerCpu(object, kCam, 4);
  for (auto _ : state) benchmark::DoNotOptimize(blurLayerCpu(layer, kernel));
  state.counters["layer_px"] = static_cast<double>(layer.total());
  state.counters["kernel"] = kernel.rows;
}
BENCHMARK(BM_BlurPass300)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_Rasterise300(benchmark::State& state) {
  cv::setNumThreads(1);
  const cv::Mat kernel = *buildBlurKernel({PsfKind::kExact, 3.0, 5.0, 0.4});
  const PreparedObject object = prepared(kernel);
  for (auto _ : state) benchmark::DoNotOptimize(rasteriseLayerCpu(object, kCam, static_cast<int>(state.range(0))));
}
BENCHMARK(BM_Rasterise300)->Arg(4)->Unit(benchmark::kMillisecond);

// The whole frame: kernel, rasterise (S = 4), blur, composite, quantise.
void BM_CompositeFrame300(benchmark::State& state) {
  cv::setNumThreads(1);
  const cv::Mat frame(768, 1024, CV_8UC1, cv::Scalar(80));
  MarkerLevels levels;
  levels.levels = {20, 220};
  const CompositeRequest req{kCam, kPose, {PsfKind::kExact, 3.0, 5.0, 0.4}, levels};
  const VirtualObject twin = makeTwin(0, 0, 93);
  for (auto _ : state) benchmark::DoNotOptimize(compositeFrame(frame, 255, twin, req, {}, nullptr));
}
BENCHMARK(BM_CompositeFrame300)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace blurmatch::render

// main(): bench/benchmark_main.cpp.

// The CPU reference path (OpenCV): rasterise the prepared object into a
// premultiplied gray + alpha layer, blur it with the kernel, composite it over
// the frame. The GL path (gl_compositor.h) does the same steps on the GPU and
// is tested against this one.
#pragma once

#include <opencv2/core.hpp>

#include "render/prepared_object.h"
#include "render/render_types.h"

namespace blurmatch::render {

// The object over object.layerBox at `samplesPerPx` x `samplesPerPx` samples
// per pixel (sample (i, j) of pixel (x, y) at x - 1/2 + (i + 1/2) / S, ...), each
// sample the nearest primitive's level along its ray, averaged per pixel:
// CV_32FC2 (premultiplied level, coverage alpha) of the layer box's size. An
// empty layer box gives an empty Mat.
cv::Mat rasteriseLayerCpu(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx);

// What rasteriseLayerCpu costs: every primitive meets every sample of every
// pixel of its sensor box within the layer (primitives x S^2 x covered pixels).
struct CpuRasterCost {
  int primitives = 0;
  double coveredPixels = 0;  // the primitives' boxes within the layer, summed
  double samples = 0;        // coveredPixels x S^2: the ray-primitive tests
  double seconds = 0;        // CPU seconds, about (one core of the reference machine)
};
CpuRasterCost estimateRasteriseCpu(const PreparedObject& object, int samplesPerPx);

// The CPU path's bound a frame (docs/input-limits.md; composite --force lifts
// it): 16 frame-filling triangles at 16 x 16 samples on 640 x 480 take about 24 s.
inline constexpr double kMaxCpuCompositeSeconds = 20;

// The layer convolved with `kernel` (CV_32FC1, odd square, centred), zero
// outside the layer: out(p) = sum_d K(d) layer(p - d). Same size and type.
cv::Mat blurLayerCpu(const cv::Mat& layer, const cv::Mat& kernel);

// out = premultiplied + (1 - alpha) * frame over the part of `layerBox` inside
// the frame; `frame` is CV_32FC1 of the image's size, changed in place.
void compositeLayerCpu(const cv::Mat& layer, const cv::Rect& layerBox, cv::Mat& frame);

}  // namespace blurmatch::render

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

// The layer convolved with `kernel` (CV_32FC1, odd square, centred), zero
// outside the layer: out(p) = sum_d K(d) layer(p - d). Same size and type.
cv::Mat blurLayerCpu(const cv::Mat& layer, const cv::Mat& kernel);

// out = premultiplied + (1 - alpha) * frame over the part of `layerBox` inside
// the frame; `frame` is CV_32FC1 of the image's size, changed in place.
void compositeLayerCpu(const cv::Mat& layer, const cv::Rect& layerBox, cv::Mat& frame);

}  // namespace blurmatch::render

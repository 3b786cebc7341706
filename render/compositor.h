// One frame composited: the virtual object drawn at the estimated pose with the
// estimated blur over the frame, on the GL path when a GlCompositor is given,
// else on the CPU reference path; then (optionally) the frame's noise matched.
//
//   CompositeRequest req{camera, pose, blur, levels};
//   auto out = compositeFrame(frame, object, req, {}, gl.get());  // gl may be null
#pragma once

#include <cstdint>
#include <optional>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "render/frame_levels.h"
#include "render/gl_compositor.h"
#include "render/objects.h"
#include "render/render_types.h"

namespace blurmatch::render {

struct CompositeRequest {
  RenderCamera camera;
  MarkerPose pose;
  BlurSpec blur;        // the estimated PSF
  MarkerLevels levels;  // the real marker's, measured in the same frame
};

struct CompositeOptions {
  bool blur = true;        // false: the object drawn sharp (pixel aperture only)
  int samplesPerPx = 4;    // S x S samples per pixel
  bool matchNoise = false; // add noise like the frame's (levels' sigmas) where the object is
  uint64_t noiseSeed = 0;
  // response curve and vignetting: TODO(model) none of the estimator's models
  // provides them yet, so they are not offered (docs/render.md).
};

struct CompositeResult {
  cv::Mat image;        // the frame's type and size
  cv::Rect layerBox;    // where the object was drawn (may reach beyond the image)
  bool usedGl = false;
};

// `frame` is CV_8UC1 or CV_16UC1; fullScale the largest value (255, 4095, ...).
// Errors: prepareObject's (pose, distortion), buildBlurKernel's, and with `gl`
// the GL path's (texture limits, GL errors); the frame is then not changed.
Expected<CompositeResult> compositeFrame(const cv::Mat& frame, double fullScale, const VirtualObject& object,
                                         const CompositeRequest& request, const CompositeOptions& options,
                                         GlCompositor* gl);

// Thumbnails of `images` (8-bit, or 16-bit scaled by fullScale) in a grid of
// up to `columns` columns, each `thumbWidth` wide, on a dark background: CV_8UC1.
cv::Mat contactSheet(const std::vector<cv::Mat>& images, double fullScale, int columns = 4, int thumbWidth = 320);

}  // namespace blurmatch::render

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

// The light fall-off of effects.md's `vignetting`: gain 1 + k1 rho^2 + k2 rho^4,
// rho = distance from (cx, cy) over half the image diagonal.
struct VignettingField {
  double k1 = 0, k2 = 0;
  double cx = 0, cy = 0;  // pixels (the principal point)
  double gain(double u, double v, int width, int height) const;
};

struct CompositeOptions {
  bool blur = true;        // false: the object drawn sharp (pixel aperture only)
  int samplesPerPx = 4;    // S x S samples per pixel
  bool matchNoise = false; // add noise like the frame's (levels' sigmas) where the object is
  uint64_t noiseSeed = 0;
  // Beyond blur (Klein and Murray), when the model knows them (`blurmatch
  // diagnose` fits them): the object is composited in the camera's linear
  // signal, through the inverse of the response curve (effects.md's
  // `response_curve`: output = fs (x / fs)^(1 / gamma)), and lit with the
  // vignetting field, relative to the marker's centre (the twin's levels are
  // the real marker's, which already hold the gain there), applied after the
  // blur as in effects.md's order of image formation.
  std::optional<double> responseGamma;
  std::optional<VignettingField> vignetting;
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

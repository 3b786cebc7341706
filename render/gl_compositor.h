// The GL path: GLFW hidden window, OpenGL 3.3 core (libepoxy). Renders the
// prepared object into a float target at S x S samples per pixel through
// glProjection (projection.h), averages the samples per pixel, blurs the
// premultiplied layer with the kernel as a texture (a GLSL pass over the
// layer box only), composites over the frame and reads the result back. The
// same steps and numbers as cpu_compositor.h; the two agree to 1 DN (tested).
//
// Not thread-safe: one GlCompositor per thread, and no probeOpenGl() call
// while one is alive on another thread (GLFW is main-thread only).
#pragma once

#include <memory>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "render/gl_probe.h"
#include "render/prepared_object.h"
#include "render/render_types.h"

namespace blurmatch::render {

class GlCompositor {
 public:
  // Opens the hidden window and builds the shaders. Unavailable (with the
  // reason) without an X display or an OpenGL 3.3 core context; Internal if a
  // shader does not compile (the log in the message).
  static Expected<std::unique_ptr<GlCompositor>> create();
  ~GlCompositor();
  GlCompositor(const GlCompositor&) = delete;
  GlCompositor& operator=(const GlCompositor&) = delete;

  const GlInfo& info() const { return info_; }

  // The layer (CV_32FC2 premultiplied level, alpha over object.layerBox) as
  // rasteriseLayerCpu makes it, blurred with `kernel` when it is not empty.
  // InvalidArgument when the layer at S samples exceeds the GL texture size
  // limit; Unavailable for an object's textures of different sizes (they are
  // one array texture here) or beyond the GL limits; Internal on a GL error.
  Expected<cv::Mat> renderLayer(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx,
                                const cv::Mat& kernel);

  // renderLayer, then out = premultiplied + (1 - alpha) * frame on the GPU over
  // the layer box inside the frame (CV_32FC1, changed in place). Also returns
  // the blurred layer (for noise matching).
  Expected<cv::Mat> composite(const PreparedObject& object, const RenderCamera& camera, int samplesPerPx,
                              const cv::Mat& kernel, cv::Mat& frame);

 private:
  GlCompositor() = default;
  struct Gl;
  std::unique_ptr<Gl> gl_;
  GlInfo info_;
};

}  // namespace blurmatch::render

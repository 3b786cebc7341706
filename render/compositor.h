// One frame composited: the virtual object drawn at the estimated pose with the
// estimated blur over the frame, on the GL path when a GlCompositor is given,
// else on the CPU reference path; then (optionally) the frame's noise matched.
//
//   CompositeRequest req{camera, pose, blur, levels};
//   auto out = compositeFrame(frame, object, req, {}, gl.get());  // gl may be null
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include <opencv2/core.hpp>

#include "config/config.h"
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
  // Beyond blur (Klein and Murray), when the model knows them (`blurmatch
  // diagnose` fits them): the object is composited in the camera's linear
  // signal (transfer.toLinear, then back through transfer.toOutput), and lit
  // with the gain field relative to the marker's centre (the twin's levels are
  // the real marker's, which already hold the gain there), applied after the
  // blur as in effects.md's order of image formation.
  PixelTransfer transfer;
  // The CPU path refuses a frame whose rasterising would cost more than
  // kMaxCpuCompositeSeconds (render/cpu_compositor.h) unless forced.
  bool force = false;
};

struct CompositeResult {
  cv::Mat image;        // the frame's type and size
  cv::Rect layerBox;    // where the object was drawn (may reach beyond the image)
  bool usedGl = false;
};

// `frame` is CV_8UC1 or CV_16UC1; fullScale the largest value (255, 4095, ...).
// Errors: prepareObject's (pose, distortion), buildBlurKernel's, and with `gl`
// the GL path's (texture limits, GL errors); without it, InvalidArgument when
// the CPU path would cost beyond its bound (the estimate, the primitives, samples
// and covered pixels named; options.force lifts it); the frame is then not changed.
Expected<CompositeResult> compositeFrame(const cv::Mat& frame, double fullScale, const VirtualObject& object,
                                         const CompositeRequest& request, const CompositeOptions& options,
                                         GlCompositor* gl);

// A colour camera's frame: its raw Bayer mosaic (docs/session-format.md,
// "Colour cameras"). Each channel is drawn as the lens forms it: its own PSF
// (R's and B's defocus, the motion green's), its own magnification about the
// principal point (lateral chromatic aberration: channel c's image point is
// p0 + (1 + m_c)(p - p0) of the pinhole's), the object's albedo of that
// channel, lit to the real marker's levels of that channel.
struct ChannelRequest {
  BlurSpec blur;
  double lateral = 0;   // m_c (green: 0)
  MarkerLevels levels;  // the real marker's, measured on this channel's sites
};
struct BayerRequest {
  RenderCamera camera;  // the green channel's (the estimate's pose is green's)
  MarkerPose pose;
  BayerPattern pattern = BayerPattern::kRG;
  std::array<ChannelRequest, 3> channels;  // R, G, B
};

// The object drawn into a Bayer mosaic (CV_8UC1 or CV_16UC1) in the camera's
// own domain: each channel's layer rendered and blurred as above, composited in
// the linear signal (options.transfer, as compositeFrame) at that channel's
// sites only, each site's noise from its channel's plateaus (options.matchNoise),
// the mosaic rounded and clamped. options.blur false: every channel sharp.
// `gl`: each channel's layer from the GL path (renderLayer), the sites
// composited here. Errors as compositeFrame's (the GL path's Unavailable for
// textures of different sizes: the caller draws on the CPU path).
Expected<CompositeResult> compositeBayerFrame(const cv::Mat& mosaic, double fullScale, const VirtualObject& object,
                                              const BayerRequest& request, const CompositeOptions& options,
                                              GlCompositor* gl);

// The contact sheet is bounded whatever the session: at most
// kContactSheetMaxFrames thumbnails (spread evenly over a longer session), each
// within a thumbWidth x thumbWidth box with its aspect kept (at least 1 px a
// side), so contact.png is at most 4 x 16 thumbnails of 320 x 320 px (1.3 x
// 5.2 Mpx) for frames of any size or shape.
inline constexpr size_t kContactSheetMaxFrames = 64;

// The thumbnail's size for an image: within box x box, the aspect kept.
cv::Size contactThumbnailSize(cv::Size image, int box);
// An image's thumbnail for the sheet (CV_8UC1; 16-bit scaled by fullScale).
cv::Mat contactThumbnail(const cv::Mat& image, double fullScale, int box = 320);
// Whether frame i of n is one of the at most `maxFrames` the sheet shows.
bool onContactSheet(size_t i, size_t n, size_t maxFrames = kContactSheetMaxFrames);

// Thumbnails of `images` (8-bit, or 16-bit scaled by fullScale; thumbnails from
// contactThumbnail are used as they are) in a grid of up to `columns` columns,
// each within `thumbWidth` x `thumbWidth`, on a dark background: CV_8UC1, or
// CV_8UC3 (BGR) when any image has three channels (a colour session's
// demosaiced pictures; grey ones shown grey). The first kContactSheetMaxFrames
// images at most.
cv::Mat contactSheet(const std::vector<cv::Mat>& images, double fullScale, int columns = 4, int thumbWidth = 320);

}  // namespace blurmatch::render

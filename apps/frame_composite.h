// One frame's process D for the command line (`blurmatch composite`, `blurmatch run`):
// the estimate (run here or given), the real marker's levels measured in the
// frame, and the virtual object drawn at the estimated pose with the estimated
// blur over the frame, on the GL path when there is one.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "estimation/camera_model.h"
#include "estimation/colour/bayer_estimate.h"
#include "estimation/estimator.h"
#include "render/compositor.h"
#include "render/gl_compositor.h"
#include "render/objects.h"
#include "session/camera_model_file.h"
#include "session/session.h"

namespace blurmatch::app {

// A colour frame's R or B channel (docs/outputs.md, "Colour cameras").
struct ChannelFacts {
  std::string status = "unreadable";  // the channel's own fit
  double rPx = 0;
  double lateral = 0;  // NaN where the corners do not tell it
};

// What the compositor needs of one frame's estimate.
struct FrameFacts {
  std::string status = "unreadable";
  std::string message;
  int markerId = -1;
  render::BlurSpec blur;
  std::optional<render::MarkerPose> pose;
  std::array<cv::Point2d, 4> corners{};
  double timeUs = 0;  // the estimate's stages A-C (0 when read from a file)
  // A Bayer frame's R and B (the fields above: the green channel's); none for
  // a monochrome frame, or a colour frame whose green fit failed.
  std::optional<std::array<ChannelFacts, 2>> colour;
};

FrameFacts factsFromEstimate(const estimation::FrameEstimate& e, double sizeM, render::PsfKind kind);
FrameFacts factsFromColourEstimate(const estimation::colour::ColourFrameEstimate& e, double sizeM,
                                   render::PsfKind kind);

// `blurmatch estimate --json` output: {"psf_family", "frames": [{index, status,
// psf, pose, corners_px}]}, by frame index. `family` is set from the file's
// psf_family. InvalidArgument naming the file and the frame at fault.
Expected<std::map<int64_t, FrameFacts>> readEstimateFile(const std::string& path, double sizeM, std::string& family);

// Per session: the cameras, the object, the PSF family and the options.
struct FrameCompositor {
  render::RenderCamera camera;
  estimation::CameraModel estimationCamera;
  double sizeM = 0;
  double fullScale = 255;
  render::VirtualObject object;
  render::PsfKind kind = render::PsfKind::kExact;
  estimation::EstimatorOptions estimator;
  render::CompositeOptions options;
  render::GlCompositor* gl = nullptr;  // null: the CPU path
  bool hasPose = true;  // false: no intrinsics or marker size (estimate only)
  // A colour camera's Bayer pattern (kNone: monochrome): each frame estimated
  // on its mosaic (estimation/colour) and the object drawn into the mosaic,
  // each channel with its own PSF and magnification, unless perChannelPsf is
  // false (every channel drawn with green's PSF, no lateral shift: for comparison).
  BayerPattern pattern = BayerPattern::kNone;
  estimation::colour::ColourOptions colourOptions;
  bool perChannelPsf = true;
  // The camera model applied (estimator.cameraModel), for the drawing too: its
  // extra Gaussian drawn with the estimated PSF, its pixel transfer in options.
  std::shared_ptr<const estimation::model::AppliedCameraModel> cameraModel;
};

// From session.json: InvalidArgument (naming session.json and the field) when
// the camera has no intrinsics or the marker no size; makeObject's errors for
// `objectSpec` (cube, twin[:DX,DY], FILE.obj). A Bayer session gets its
// pattern; an RGB8 session is Unsupported.
Expected<FrameCompositor> makeFrameCompositor(const session::SessionInfo& info, const std::string& sessionDir,
                                              const std::string& objectSpec, render::PsfKind kind);
// The same for a live view, which also runs without a pose: a session without
// intrinsics or marker size gets the estimator alone (PSF, no pose, no object;
// hasPose false) instead of an error.
Expected<FrameCompositor> makeLiveCompositor(const session::SessionInfo& info, const std::string& sessionDir,
                                             const std::string& objectSpec, render::PsfKind kind);

// What the camera model knows (`--model FILE`, read and checked against the
// session's camera by loadCameraModel, apps/camera_model_use.h), for the estimate and
// the drawing alike. The estimator gets what applyCameraModel gives it (the
// model applied through its effects: response, gain field, psf hooks, lens).
// The object is drawn through the model's lens and with its extra Gaussian,
// and composited through the model's response and lit by its gain field:
// `response` / `gain` false leave out the effects with a response / gain hook
// (composite's --response none, --vignetting none). Where the model's r
// varies with depth, the estimate applies it and the object is drawn with r at
// the marker centre (each frame's note says so). Returns what was used, e.g.
// "response_curve gamma 2.2, vignetting k1 -0.3 k2 0 cx 320 cy 240".
// InvalidArgument naming `path` (another camera's size).
Expected<std::string> useCameraModel(session::CameraModelFile model, const std::string& path,
                                     const session::SessionInfo& info, bool response, bool gain,
                                     FrameCompositor& setup);

// The renderer's pixel transfer from an applied camera model (render/ knows no effect).
render::PixelTransfer pixelTransferOf(const std::shared_ptr<const estimation::model::AppliedCameraModel>& model);

struct FrameComposite {
  FrameFacts facts;
  cv::Mat image;    // the composited frame, or the frame itself when `why` is set
  std::string why;  // empty: composited; else why the frame was copied through
  std::string glFailure;  // the GL path failed and the CPU path drew this frame
  std::string note;       // composited, with what of the camera model it could not draw
};

// `given`: the frame's estimate from a file; null: estimated here.
FrameComposite compositeOneFrame(const FrameCompositor& setup, const cv::Mat& image, int64_t index,
                                 const FrameFacts* given);

}  // namespace blurmatch::app

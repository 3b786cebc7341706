// From a scene to images and to a session folder (docs/session-format.md)
// with truth.jsonl; and back: a scene from an existing session's truth, to
// re-render it (replay).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>

#include <opencv2/core/mat.hpp>

#include "config/status.h"
#include "hw_sim/scene.h"
#include "session/session.h"

namespace blurmatch::hwsim {

// The optical image of a frame (CV_64FC1 albedo after PSF and pixel aperture).
Expected<cv::Mat> renderFrameOptical(const Scene& scene, const FrameSpec& frame,
                                     const std::function<void(double fraction)>& progress = {});

// The optical image of one colour channel (0 R, 1 G, 2 B) of a frame, through
// the channel's optics (chromatic_aberration) and albedos; channel 1 of a
// monochrome scene is renderFrameOptical.
Expected<cv::Mat> renderChannelOptical(const Scene& scene, const FrameSpec& frame, int channel,
                                       const std::function<void(double fraction)>& progress = {});

// The frame as the camera records it: CV_8UC1 (bit depth 8) or CV_16UC1; a
// colour scene's Bayer frame is the raw mosaic (one channel, each pixel its
// own channel's value), an RGB8 frame CV_8UC3 in OpenCV's B, G, R order.
// `noise` false renders the mean signal (still quantised). Deterministic: the
// noise seed is derived from scene.seed and frame.index.
Expected<cv::Mat> renderFrameImage(const Scene& scene, const FrameSpec& frame, bool noise,
                                   const std::function<void(double fraction)>& progress = {});

// The memory one frame of `scene` needs outside the marker's own rectangle (the
// frame-sized buffers of the optical image, the electrons and the read-out), in
// bytes; the marker's rectangle adds its lattice and accumulator (checked by the
// renderer). renderFrameImage refuses a frame beyond limits::kRenderMemoryBytes.
int64_t frameMemoryBytes(const Scene& scene);

// InvalidArgument "... would need N MiB a frame ..." if `jobs` frames rendered at
// once would exceed limits::kRenderMemoryBytes; else the number of jobs that fit
// (at most `jobs`, at least 1).
Expected<int> jobsWithinMemory(const Scene& scene, int jobs);

// Bounded rendering (docs/hw_sim.md): a scene whose costliest frame would take
// more than kMaxFrameRenderSeconds of CPU, or all of whose frames would take more
// than kMaxSceneRenderSeconds, by the renderer's cost estimate
// (estimateRenderCost), is refused before anything is written, unless forced.
inline constexpr double kMaxFrameRenderSeconds = 60;
inline constexpr double kMaxSceneRenderSeconds = 1200;

// One frame's cost estimate (InvalidArgument naming frame.where where its
// geometry cannot be rendered).
Expected<RenderCost> estimateFrameCost(const Scene& scene, const FrameSpec& frame);

struct SceneCost {
  double seconds = 0;            // all frames, CPU seconds of one core
  double worstFrameSeconds = 0;  // the costliest frame
  size_t worstFrame = 0;         // its position in scene.frames
  RenderCost worst;
};
Expected<SceneCost> estimateSceneCost(const Scene& scene);

// InvalidArgument naming the frame, the estimate ("about 280 s of CPU"), the
// bound and the scene keys that drive it, when the scene is beyond either bound
// and `force` is false.
Status checkSceneCost(const Scene& scene, bool force, bool wholeScene = true);
// The bound a frame alone: for a simulated camera (sim-camera, run --sim), which
// renders the scene's frames as they are asked for, at the scene's exposures
// (a longer exposure lengthens the motion, and the cost with it).
Status checkFrameCosts(const Scene& scene, bool force);

// session.json for the scene: source "hw_sim:<name>", the camera as recorded
// (without hidden lens_distortion), the marker's size and id, and an "hw_sim"
// block (albedos, illumination, noise, render settings, seed) that replay reads.
session::SessionInfo sessionInfoFor(const Scene& scene);
session::FrameRecord frameRecordFor(const FrameSpec& frame);
session::TruthRecord truthRecordFor(const Scene& scene, const FrameSpec& frame);

struct SimulateOptions {
  bool overwrite = false;
  int jobs = 1;       // frames rendered in parallel (each render is single-threaded)
  bool noise = true;  // false: no shot or read noise
  bool force = false;  // render a scene beyond the cost bounds (checkSceneCost)
  std::function<void(int done, int total)> progress;  // called after each frame written
  // Within a frame rendered alone (jobs 1): the fraction of it done, on the
  // caller's thread, for a large frame that takes seconds.
  std::function<void(int frame, int total, double fraction)> progressWithinFrame;
};

// Renders every frame and writes the session. The scene must come from
// parseScene or sceneFromSession (validated). Errors: the writer's (existing
// folder, I/O), or a render failure (internal).
Status writeSimulatedSession(const Scene& scene, const std::filesystem::path& out, const SimulateOptions& options);

// A scene that re-renders an existing session's truth.jsonl: the camera and
// marker of its session.json, exposures and timestamps from frames.jsonl, the
// photometry from its "hw_sim" block when there is one (else the defaults).
// `path` is the session folder or its truth.jsonl. InvalidArgument / NotFound
// naming the file and field when something needed is missing.
Expected<Scene> sceneFromSession(const std::filesystem::path& path);

}  // namespace blurmatch::hwsim

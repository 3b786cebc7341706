// One frame in, the camera's blur and a blur-free pose out: the seed's processes
// (A) detection, (B) edge profiles and PSF fit, (C) corners and pose.
//
//   EstimatorOptions opt;                     // exact family, 64 directions
//   opt.expectedId = 93;
//   FrameEstimate e = estimateFrame(image, &camera, 0.100, opt);
//   if (e.status == "ok") use(e.psf.rPx, e.psf.lPx, e.psf.thetaRad, e.pose);
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "estimation/camera_model.h"
#include "estimation/corners.h"
#include "estimation/mtf.h"
#include "estimation/model/applied_model.h"
#include "estimation/model/model_uncertainty.h"
#include "estimation/psf_fit.h"

namespace blurmatch::estimation {

struct EstimatorOptions {
  PsfFamily family = PsfFamily::kExact;
  int directions = 64;            // profiles across the circular edge, evenly spaced in marker angle
  std::optional<int> expectedId;  // frames with another ID: "wrong_id"
  double saturationLevel = 0;     // full-scale value; 0: 255 for 8-bit, 65535 for 16-bit images
  double minSidePx = 40.0;        // shorter marker sides: "too_small"
  int minDirections = 12;         // fewer clean profiles: "too_blurred"
  double bandHalfWidthPx = 1.0;   // lateral half-width of each profile's pixel band
  // The camera model where one is known (`--model FILE`, from `blurmatch
  // diagnose --save-model`), applied through its effects (model/applied_model.h):
  // the frame is first taken to the camera's linear signal (the inverse of its
  // response, into 16 bits) and divided by its gain field, so that the blurred
  // edges are the symmetric ones of the edge model and the levels around the
  // marker are flat; the exact family's PSF gets the Gaussian variance its psf
  // hooks add (r and l are then the defocus and the motion alone), and where a
  // psf hook scales r with the depth (a focus plane), each profile's r is
  // r_centre times that scale at the depth of its edge point (from the
  // detection's homography and, for the absolute depth, the intrinsics and the
  // marker size); r is reported at the marker centre. What the estimate cannot
  // apply is said in the frame's message. Null: the camera as it comes.
  std::shared_ptr<const model::AppliedCameraModel> cameraModel;
  // The camera model's own uncertainty (model/model_uncertainty.h: each of its
  // parameters with a sigma, as the model moved by it), carried into the exact
  // family's r, l and theta: PsfEstimate::covModel, added to cov, and the
  // intervals widened by it. Null or empty: the model taken as exact.
  std::shared_ptr<const model::ModelUncertainty> modelUncertainty;
  // The exact family's 95 % intervals (PsfEstimate::interval95): the profile
  // likelihood near a bound costs about 3 ms a frame; a caller that only
  // starts from the estimates (diagnose, composite) turns them off.
  bool intervals = true;
  // A colour camera's raw mosaic (estimation/colour/bayer_estimate.h): (B)
  // and (C) take only the pixels of `lattice` (one channel's sites, each at
  // its own position, against the edge model of its own pixel), and (A)
  // detects the marker in `detectionImage` where it is given (an image of the
  // mosaic's size interpolated for detection alone; its type as the frame's).
  SampleLattice lattice;
  cv::Mat detectionImage;
  // The frame's detection where it is already made (the channels of one
  // mosaic share it): (A) is then not run again. Null: (A) runs.
  std::shared_ptr<const Detection> detection;
};

struct EdgeEstimate {
  double normalRad = 0;  // the circle's outward normal at the profile (image axes, atan2(y, x))
  double widthPx = 0;    // exact: r + l |cos(normal - theta)| (support); paper: the fitted d
  double rms = 0;        // residual RMS of the profile's pixels, grey levels
};

struct FrameEstimate {
  // "ok", or why not: no_marker, wrong_id, partial, too_small, saturated,
  // unreadable, too_blurred, fit_failed.
  std::string status = "unreadable";
  std::string message;  // empty when ok and nothing to warn about; else the reason or a warning
  int markerId = -1;
  PsfEstimate psf;
  std::optional<Pose> pose;             // only with intrinsics and a marker size
  std::array<cv::Point2d, 4> corners{};  // blur-free corners (marker.md order), px
  std::vector<EdgeEstimate> edges;
  // MTF50 of the fitted PSF (estimation/mtf.h, with the pixel aperture and a
  // camera model's extra Gaussian): along each side's normal in the sensor
  // (side i from corner i to i + 1, marker.md's order), as a slanted-edge tool
  // measuring that side would; and along the motion (theta) and across it, the
  // PSF's extremes. Set for ok frames (and those whose pose alone failed).
  std::array<Mtf50, 4> sideMtf50{};
  Mtf50 mtf50AlongMotion, mtf50AcrossMotion;
  double timeUs = 0;  // stages A-C, this thread's CPU time (CLOCK_THREAD_CPUTIME_ID), microseconds
  // The same split by stage (thread CPU time, microseconds): (A) detection,
  // (B) edge profiles and the PSF fit, (C) corners and pose. A stage that did
  // not run (an earlier one failed) is 0.
  double detectUs = 0, psfUs = 0, cornersUs = 0;
};

// Estimates one frame (CV_8UC1 or CV_16UC1). `camera` may be null (no pose);
// markerSizeM <= 0 also means no pose. Never throws: every failure is a status
// with a message, and a frame that is not "ok" carries no numbers.
FrameEstimate estimateFrame(const cv::Mat& image, const CameraModel* camera, double markerSizeM,
                            const EstimatorOptions& options);

}  // namespace blurmatch::estimation

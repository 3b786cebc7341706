// Estimation on a colour camera's raw Bayer mosaic (docs/estimation.md,
// "Colour cameras"): every channel fitted from its own sites, each sample at
// its own pixel position against the edge model of its own pixel; nothing is
// demosaiced on the way into a fit (an interpolated edge is blurred and
// aliased by the interpolation). Only the detection (A) sees an interpolated
// image: the mosaic's green, filled in at the R and B sites.
//
//   ColourOptions colour;
//   colour.pattern = BayerPattern::kRG;
//   colour.axialPx = {{0.6, -0.4}};           // the lens's axial CA: the focus side
//   ColourFrameEstimate e = estimateBayerFrame(mosaic, &camera, 0.1, EstimatorOptions{}, colour);
//   e.green: r, l, theta, corners, pose (the green channel's, as a mono frame's)
//   e.colour->red.rPx, e.colour->red.lateral, e.colour->focusSide
#pragma once

#include <array>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "config/bayer.h"
#include "config/config.h"
#include "estimation/camera_model.h"
#include "estimation/edge_samples.h"
#include "estimation/estimator.h"

namespace blurmatch::estimation::colour {

// The sites of `channel` (0 R, 1 G, 2 B) in the mosaic.
SampleLattice channelLattice(BayerPattern pattern, int channel);

// The mosaic's green for detection alone: the G sites as they are, each R and
// B site the mean of its four G neighbours (the image's border mirrored). Of
// the mosaic's type (CV_8UC1 or CV_16UC1).
cv::Mat greenForDetection(const cv::Mat& mosaic, BayerPattern pattern);

struct ColourOptions {
  BayerPattern pattern = BayerPattern::kRG;
  // The lens's axial chromatic aberration, [d_R, d_B] px (effects.md:
  // channel c's signed defocus radius is s r + d_c, s the focus side). Without
  // it the focus side is unknown.
  std::optional<std::array<double, 2>> axialPx;
  // The lateral band half-widths of the profiles across the circle: the green
  // channel's (a quincunx: half the pixels; 2.5 px holds as many samples a
  // profile as a mono band of 1 px) and R's and B's (a quarter of them).
  double greenBandHalfWidthPx = 2.5;
  double redBlueBandHalfWidthPx = 3.5;
};

// R or B against G.
struct ChannelEstimate {
  std::string status = "unreadable";  // the channel's own fit: "ok" or why not (FrameEstimate's words)
  std::string message;
  double rPx = 0;                      // its defocus radius (l and theta: the green channel's)
  std::array<double, 2> rInterval95{};  // 95 %
  bool rIntervalValid = false;
  // Lateral chromatic aberration: the channel's image is p0 + (1 + m)(p - p0)
  // of green's (p0 the principal point, else the image centre), from the four
  // blur-free corners of each channel; m's standard deviation from their
  // residuals. NaN (with the reason in `message`) where the corners are not
  // told: a side along the pixel grid whose edge is sharp in this channel.
  double lateral = 0, lateralSd = 0;
  std::array<cv::Point2d, 4> corners{};
  double lPx = 0, thetaRad = 0;  // the channel's own motion fit (diagnostic: the reported motion is green's)
};

struct ColourEstimate {
  ChannelEstimate red, blue;
  // The focus side from axial chromatic aberration: +1 the marker beyond the
  // green plane of best focus, -1 in front of it (truth's defocus_sign), 0
  // where the data cannot tell (or the lens's axial CA is not known).
  int defocusSign = 0;
  std::string focusSide = "unknown";  // "beyond", "in_front", "unknown"
  std::string focusReason;            // why unknown, or the test's figures
  double focusChi2Beyond = 0, focusChi2InFront = 0;  // the two sides' chi-square against r_R, r_B
};

struct ColourFrameEstimate {
  FrameEstimate green;                  // the green channel: r, l, theta with intervals, corners, pose
  std::optional<ColourEstimate> colour;  // where green's fit is ok (or its pose alone failed)
};

// One Bayer frame (CV_8UC1 or CV_16UC1, the raw mosaic). `base` as for
// estimateFrame (its lattice, detectionImage and band half-width are set
// here per channel). Never throws.
ColourFrameEstimate estimateBayerFrame(const cv::Mat& mosaic, const CameraModel* camera, double markerSizeM,
                                       const EstimatorOptions& base, const ColourOptions& colour);

}  // namespace blurmatch::estimation::colour

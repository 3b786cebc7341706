// Process (C): blur-free corners and the pose.
//
// Each outer side of the body (black inside, white quiet zone outside) is fitted
// with the edge model of the frame's PSF family directly for the side's line:
// every pixel of a band along the side (away from the corners and the dots)
// enters with its signed distance to the line (psi, rho), the levels are free per
// stretch of the side (uneven light). `exact` uses the fitted PSF's ESF (the
// PSF is held fixed); `paper` uses Eq. 7 with its own width per side, as the seed
// applies Sec. 3.4 to the outer edges. Neighbouring lines intersect in the
// corners; the corner covariance follows from the lines' covariance.
#pragma once

#include <array>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "estimation/camera_model.h"
#include "estimation/detect.h"
#include "estimation/psf_fit.h"

namespace blurmatch::estimation {

struct CornerFit {
  bool ok = false;
  std::string message;
  std::array<cv::Point2d, 4> cornersPx{};  // marker.md order
  cv::Matx<double, 8, 8> cov = cv::Matx<double, 8, 8>::zeros();  // (u0, v0, ..., u3, v3), px^2
  bool covValid = false;
  std::array<double, 4> sideRms{};
};

// Fits the four sides. Not ok (with a message) when a side has too few clean
// pixels (blur too large for the marker's clearances) or its fit fails.
// gaussianSigmaPx: a camera model's extra Gaussian (exact family only).
// With `lens`, the detection is in undistorted coordinates (its corners and
// homography), the sides are fitted as straight lines there with distances in
// sensor pixels, and the corners come out undistorted (lens.h).
// `lattice`: the sites the sides take (a colour mosaic's one channel; edge_samples.h).
class LensUndistortion;
CornerFit fitCorners(const cv::Mat& image, const Detection& detection, const PsfEstimate& psf, PsfFamily family,
                     double gaussianSigmaPx = 0.0, const LensUndistortion* lens = nullptr,
                     const SampleLattice& lattice = {});

struct Pose {
  cv::Vec3d rvec, tvec;  // marker in the camera frame (OpenCV), metres
  cv::Matx<double, 6, 6> cov = cv::Matx<double, 6, 6>::zeros();  // (rvec, tvec)
  bool covValid = false;
  // The planar ambiguity: a square seen in perspective has two poses that fit
  // its corners (IPPE gives both); the second is tilted the other way.
  double reprojectionRmsPx = 0;  // of the chosen pose, over the four corners
  struct Alternative {
    cv::Vec3d rvec, tvec;
    double reprojectionRmsPx = 0;
    double rotationDifferenceRad = 0;  // from the chosen pose
  };
  std::optional<Alternative> alternative;
  // The chosen pose's reprojection error over the alternative's (0..1; 0: no
  // alternative). Near 1 the corners cannot tell the two apart.
  double ambiguityRatio = 0;
  // The corners cannot reject the alternative (its chi-square over the eight
  // corner coordinates within 9 of the chosen pose's) and it is a different
  // rotation (beyond three standard deviations of the chosen one's): the corners
  // do not say which of the two poses the marker has.
  bool ambiguous = false;
};

// IPPE square on the undistorted corners (both solutions), each refined by
// Levenberg-Marquardt; the one with the smaller reprojection error is chosen.
// Returns nothing if OpenCV fails or returns non-finite values.
std::optional<Pose> solvePose(const CornerFit& corners, const CameraModel& camera, double markerSizeM);

}  // namespace blurmatch::estimation

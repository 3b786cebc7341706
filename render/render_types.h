// The plain data the compositor works with: the camera, the marker's pose, the
// PSF to draw with, and the photometry of the frame. render/ keeps its own
// copies of these (no estimation/ or hw_sim/ types) so that it draws, never fits.
#pragma once

#include <array>
#include <functional>

#include <opencv2/core.hpp>

#include "config/lens_distortion.h"

namespace blurmatch::render {

// Pinhole intrinsics in pixels, pixel centres at integer coordinates
// (session-format.md), OpenCV's distortion (k1, k2, p1, p2, k3).
struct RenderCamera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};  // all zeros: none

  bool hasDistortion() const { return lens::any(distortion); }
};

// The marker in the camera frame (OpenCV conventions: x right, y down, z forward).
struct MarkerPose {
  cv::Vec3d rvec, tvec;   // marker -> camera, metres
  double markerSizeM = 0; // side of the black body: one marker unit
};

// The PSF families of the estimator (estimation/psf_fit.h), by the same names.
enum class PsfKind {
  kExact,  // disk(r) * segment(-l..+l at theta)
  kPaper,  // the seed's Eq. 5: uniform ellipse, semi-axes r + l (along theta) and r
};

struct BlurSpec {
  PsfKind kind = PsfKind::kExact;
  double rPx = 0, lPx = 0, thetaRad = 0;  // theta from image +x towards +y (y down)
  // An extra Gaussian the camera adds beyond the defocus and the motion (px),
  // when a camera model knows it: the kernel is then the PSF convolved with it.
  double gaussianSigmaPx = 0;
};

// The camera's pixel transfer beyond the blur, when a camera model knows it
// (the caller builds it from the model: render/ knows no effect): the map from
// the camera's linear signal to its output DN and back, a gain field over
// the sensor that multiplies the linear signal, and a mix of neighbouring
// pixels' linear signal after the gain (charge cross-talk). An empty function:
// none (the identity, a gain of 1, no mix).
struct PixelTransfer {
  std::function<double(double)> toLinear;      // output DN -> linear signal (DN of the same full scale)
  std::function<double(double)> toOutput;      // linear signal -> output DN
  std::function<double(double, double)> gain;  // at pixel (u, v)
  // In place over a CV_64FC1 image (a neighbour beyond it being its nearest
  // pixel inside): the mix, and its inverse.
  std::function<void(cv::Mat&)> mix, unmix;
  int mixReachPx = 0;   // how far the mix reaches
  double mixSum = 1;    // what the mix does to a uniform signal
  bool hasResponse() const { return toLinear && toOutput; }
  bool hasGain() const { return static_cast<bool>(gain); }
  bool hasMix() const { return mix && unmix; }
  bool any() const { return hasResponse() || hasGain() || hasMix(); }
};

// The real marker's levels in the frame (DN), which the twin and the cube take.
struct Photometry {
  double inkLevel = 20;
  double paperLevel = 220;
};

}  // namespace blurmatch::render

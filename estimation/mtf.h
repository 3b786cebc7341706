// The MTF of the fitted PSF, for users of slanted-edge
// tools (MTF Mapper's edge_mtf_values, ISO 12233): what an edge with normal
// phi would measure, in cycles per pixel.
//
// The exact family's PSF is disk(r) * segment(-l..l at theta) * pixel box
// (* the camera model's extra Gaussian); an edge with unit normal
// n = (cos phi, sin phi) sees the PSF's projection onto n, whose Fourier
// transform is the 2D OTF along f n (the projection-slice theorem):
//
//   MTF(f; phi) = |2 J1(2 pi r f) / (2 pi r f)|                disk
//               * |sinc(2 l f cos(phi - theta))|                 motion segment
//               * |sinc(f cos phi) sinc(f sin phi)|              pixel aperture
//               * exp(-2 pi^2 sigma^2 f^2)                       extra Gaussian
//
// with sinc(x) = sin(pi x) / (pi x). The paper family's PSF, the uniform
// ellipse of semi-axes r + l along theta and r (Eq. 5), has in place of the
// disk and segment factors |2 J1(2 pi q) / (2 pi q)| with
// q = f sqrt(((r + l) cos(phi - theta))^2 + (r sin(phi - theta))^2). MTF50 is the lowest f where it falls to
// 0.5 (at most 0.61 cy/px: the pixel aperture alone reaches 0.5 there); its
// uncertainty comes from the covariance of (r, l, theta) through the numerical
// gradient.
#pragma once

#include <array>

#include "estimation/psf_fit.h"

namespace blurmatch::estimation {

// MTF of the PSF (r, l, theta, extra Gaussian sigma) along the normal phi at f cy/px.
double psfMtf(PsfFamily family, double rPx, double lPx, double thetaRad, double gaussianSigmaPx, double normalRad,
              double cyclesPerPx);

struct Mtf50 {
  double normalRad = 0;      // the edge normal it is measured along (image axes)
  double cyclesPerPx = 0;    // MTF50
  double sd = 0;             // from the PSF's covariance; NaN when that is not valid
};

// MTF50 along `normalRad`.
Mtf50 psfMtf50(PsfFamily family, const PsfEstimate& psf, double gaussianSigmaPx, double normalRad);

}  // namespace blurmatch::estimation

// The optical PSF on hw_sim's fine grid, and the same PSF with the pixel aperture.
//
// The fine grid has S x S cells per pixel. The PSF kernel P(d) is the PSF's mass
// over the cell at offset d (cells) from the PSF's centre, i.e. over
// [(d - 1/2) / S, (d + 1/2) / S] px in each axis, built by brute force:
// the disk (defocus, radius r) with the exact area of disk-cell intersection,
// swept along the motion segment from -l to +l at angle theta (image +x towards
// +y) at N >= 4 l S positions, optionally convolved with a cell-integrated
// Gaussian (gaussian_blur). P sums to 1.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/status.h"

namespace blurmatch::hwsim {

struct PsfShape {
  double rPx = 0;             // defocus disk radius (>= 0)
  double lPx = 0;             // motion half-length (>= 0)
  double thetaRad = 0;        // motion direction
  double gaussianSigmaPx = 0; // extra Gaussian (gaussian_blur), >= 0
};

// Area of the intersection of the disk of radius r centred at the origin with
// the rectangle [x1, x2] x [y1, y2] (x1 <= x2, y1 <= y2). Exact (closed form).
double diskRectArea(double r, double x1, double x2, double y1, double y2);

// The cell-integrated PSF on the fine grid, (2 half + 1)^2 cells centred on 0.
struct FinePsf {
  int samplesPerPx = 8;
  int half = 0;
  std::vector<double> mass;  // row-major, mass[(dy + half) * (2 half + 1) + dx + half]
  double at(int dx, int dy) const { return mass[static_cast<size_t>((dy + half) * (2 * half + 1) + dx + half)]; }
};

// Builds P. InvalidArgument if a parameter is negative or not finite, or the
// kernel would exceed 4096 cells across (r + l + 4 sigma too large for S).
Expected<FinePsf> buildFinePsf(const PsfShape& shape, int samplesPerPx);

// The PSF convolved with the pixel aperture (a 1 x 1 px box), ready to scatter
// one source pixel's light onto the output pixels within `radius` of it.
//   pixel(D): the weight a uniform source pixel q gives output pixel q + D;
//   flipped(ay, ax; D): the weight its fine cell (ay, ax) gives q + D is
//   flipped[(ay - S Dy + S R) * stride + (ax - S Dx + S R)].
struct ApertureKernel {
  int samplesPerPx = 8;
  int radius = 0;  // R
  int stride = 0;  // 2 S R + S
  std::vector<float> flipped;
  std::vector<double> pixel;  // (2R + 1)^2, row-major from D = (-R, -R); sums to 1
  double pixelAt(int dx, int dy) const {
    return pixel[static_cast<size_t>((dy + radius) * (2 * radius + 1) + dx + radius)];
  }
  // Scatters a uniform source pixel (qx, qy) of value v (no edge crosses it)
  // through `pixel`, into the accumulator as below.
  void scatterUniform(double v, int qx, int qy, double* acc, int ax0, int ay0, int aw) const {
    const int R = radius, n = 2 * R + 1;
    for (int Dy = -R; Dy <= R; ++Dy) {
      double* row = acc + static_cast<size_t>((qy + Dy - ay0) * aw + (qx - R - ax0));
      const double* kr = &pixel[static_cast<size_t>((Dy + R) * n)];
      for (int i = 0; i < n; ++i) row[i] += v * kr[i];
    }
  }
  // Scatters the S x S fine cells of source pixel (qx, qy) (`fine`, row-major)
  // onto the output pixels within R of it, in the accumulator `acc` whose rows
  // are `aw` wide and start at (ax0, ay0).
  void scatterFineCells(const float* fine, int qx, int qy, double* acc, int ax0, int ay0, int aw) const {
    const int S = samplesPerPx, R = radius, SR = S * R;
    const float* F = flipped.data();
    for (int Dy = -R; Dy <= R; ++Dy) {
      double* row = acc + static_cast<size_t>((qy + Dy - ay0) * aw + (qx - ax0));
      for (int Dx = -R; Dx <= R; ++Dx) {
        float s = 0.0f;
        for (int ay = 0; ay < S; ++ay) {
          const float* fr = F + static_cast<size_t>((ay - S * Dy + SR) * stride + (SR - S * Dx));
          const float* ar = fine + static_cast<size_t>(ay * S);
          for (int ax = 0; ax < S; ++ax) s += ar[ax] * fr[ax];
        }
        row[Dx] += s;
      }
    }
  }
};

// Adds the accumulator (rows `aw` wide from (ax0, ay0), `ah` rows) to the
// CV_64FC1 image `out` where they overlap.
void addAccumulator(const std::vector<double>& acc, int ax0, int ay0, int aw, int ah, cv::Mat& out);

ApertureKernel makeApertureKernel(const FinePsf& psf);

}  // namespace blurmatch::hwsim

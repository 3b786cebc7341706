// hw_sim's optical image: the marker scene through the (distorted) pinhole, the
// optical PSF (defocus * motion, optionally varying with depth, optionally times
// a Gaussian) and the pixel aperture, by brute force on a supersampled grid.
//
// How (see docs/hw_sim.md): every pixel whose footprint may hold a colour
// boundary (a distance test in marker coordinates) is split into S x S fine
// cells; a cell near a boundary is sampled E x E more times, so its value is
// its area-averaged albedo. Each ray goes pixel -> undistorted normalized
// coordinates (Newton on OpenCV's model) -> the marker plane -> marker
// coordinates -> albedo. Each source pixel then scatters its light, minus the
// background level, through the PSF-with-aperture kernel of its own defocus
// radius (one kernel per radius bin under defocus_gradient). No closed-form
// edge model is used anywhere.
#pragma once

#include <array>
#include <functional>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "config/status.h"
#include "hw_sim/camera_model.h"
#include "hw_sim/marker_painter.h"
#include "hw_sim/psf_kernel.h"

namespace blurmatch::hwsim {

struct RenderSettings {
  int samplesPerPx = 8;       // S: fine cells per pixel along each axis (>= 1; 8 is the floor scenes accept)
  int edgeSubsamples = 8;     // E: samples per fine cell along each axis where a boundary crosses it
  double defocusBinPx = 0.05; // radius bin width under defocus_gradient
};

struct OpticalFrame {
  std::array<double, 3> rvec{};  // marker -> camera, OpenCV conventions
  std::array<double, 3> tvec{};  // metres
  PsfShape psf;                  // at the marker centre
  // defocus_gradient: the focus distance w_f; r(w) = r_px |1/w_f - 1/w| / |1/w_f - 1/z_c|.
  std::optional<double> defocusFocusM;
};

// The marker plane's geometry for a pose: marker coordinates of a camera ray.
struct PlanePose {
  std::array<double, 9> R{};  // row-major rotation, camera <- marker
  std::array<double, 3> t{};
  double sizeM = 1;
  static PlanePose fromRvecTvec(const std::array<double, 3>& rvec, const std::array<double, 3>& tvec, double sizeM);
  // Camera-frame point of marker point (x, y) in marker units.
  std::array<double, 3> toCamera(double x, double y) const;
  // The ray (nx, ny, 1) hits the plane at marker (x, y), depth z; false if it
  // misses (parallel, or behind the camera).
  bool intersect(double nx, double ny, double& x, double& y, double& z) const {
    const double n0 = R[2], n1 = R[5], n2 = R[8];  // plane normal = third column
    const double nd = n0 * nx + n1 * ny + n2;
    if (nd == 0.0) return false;
    const double s = (n0 * t[0] + n1 * t[1] + n2 * t[2]) / nd;
    if (!(s > 0.0)) return false;
    const double px = s * nx - t[0], py = s * ny - t[1], pz = s - t[2];
    x = (R[0] * px + R[3] * py + R[6] * pz) / sizeM;
    y = (R[1] * px + R[4] * py + R[7] * pz) / sizeM;
    z = s;
    return true;
  }
};

// The defocus radius at depth w under defocus_gradient (see OpticalFrame).
double defocusRadiusAtDepth(double rCentrePx, double focusM, double centreDepthM, double depthM);

// Renders the optical image: the blurred, pixel-integrated albedo, CV_64FC1 of
// the camera's size (the background albedo where the marker's light does not
// reach). InvalidArgument if the marker's quiet zone is not entirely in front
// of the camera, if a PSF parameter is invalid, or defocus_gradient is given
// with the marker centre at the focus distance while r_px > 0. `progress`, if
// given, is called on the calling thread with the fraction of the marker's rows
// done (0 first, then about every 2 %), for a frame that takes seconds.
Expected<cv::Mat> renderOptical(const PinholeCamera& camera, const MarkerLook& look, const OpticalFrame& frame,
                                const RenderSettings& settings = {},
                                const std::function<void(double fraction)>& progress = {});

// What a frame's render costs, estimated before it is done from the renderer's
// own cost model: the kernels it builds (the disk swept along the motion over
// (2 r S)^2 fine cells at 4 l S positions, the Gaussian over (8 sigma S)^2 cells
// times 8 sigma S, the pixel aperture's box sums), the cells and samples of the
// pixels a boundary may cross (S^2 cells, E^2 samples in a boundary's cells) and
// the scatter of every source pixel through the kernel ((2 R + 1)^2 weights, S^2
// times that for a pixel split into cells). In CPU seconds of one core of the
// reference machine (docs/hw_sim.md, "Bounded rendering"); within a factor of
// about two of the measured time.
struct RenderCost {
  double seconds = 0;          // the whole frame
  double kernelSeconds = 0;    // building the PSF-with-aperture kernels
  double samplingSeconds = 0;  // the lattice, the cells and their samples
  double scatterSeconds = 0;   // every source pixel through its kernel
  int64_t sourcePixels = 0;    // pixels of the projected quiet zone plus the kernel's reach
  int64_t edgePixels = 0;      // of those, about how many a boundary may cross
  int kernelRadiusPx = 0;      // R
  int64_t kernels = 1;         // distinct kernels (radius bins under defocus_gradient)
};

// InvalidArgument where renderOptical would refuse the frame's geometry.
Expected<RenderCost> estimateRenderCost(const PinholeCamera& camera, const MarkerLook& look, const OpticalFrame& frame,
                                        const RenderSettings& settings = {});

}  // namespace blurmatch::hwsim

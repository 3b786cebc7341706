// Peers' markers (OpenCV ArUco, AprilTag) rendered by hw_sim's brute force, for
// benchmarks that compare detectors on their own markers at the same blur.
//
// A peer marker is a square grid of black and white cells (the caller supplies
// the bits, e.g. from cv::aruco::drawMarker or apriltag_to_image, one pixel per
// cell) on a white quiet zone, on a plane posed like our marker. It is rendered
// exactly as renderOptical renders ours (docs/hw_sim.md): pixels near a colour
// boundary split into S x S cells, cells near a boundary sampled E x E more
// times, each source pixel's light scattered through the PSF-with-aperture
// kernel (buildFinePsf + makeApertureKernel). No closed-form edge model.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "config/status.h"
#include "hw_sim/camera_model.h"
#include "hw_sim/renderer.h"

namespace blurmatch::hwsim {

struct GridMarker {
  int cells = 0;               // n: the grid is n x n cells
  std::vector<uint8_t> white;  // n * n, row-major, row 0 at the top (marker +y), 1 = white
  double sizeM = 0.1;          // side of the n x n grid (for ArUco and AprilTag: the black border's outer side)
  int quietCells = 2;          // white margin around the grid, in cells
  double inkAlbedo = 0.05;
  double paperAlbedo = 0.85;
  double backgroundAlbedo = 0.3;  // the plane beyond the quiet zone
};

// The grid from a CV_8UC1 image with one pixel per cell (> 127: white), e.g.
// cv::aruco::drawMarker(dict, id, 6, img, 1) for a 4x4 ArUco marker (its black
// border included), or AprilTag's tag image cropped to its black border.
// InvalidArgument if the image is empty, not square or not CV_8UC1.
Expected<GridMarker> gridMarkerFromImage(const cv::Mat& cellsImage, double sizeM);

// The grid's outer corners in marker coordinates (side 1, centred, y up), in the
// order of ArUco's object points: (-1/2, 1/2), (1/2, 1/2), (1/2, -1/2), (-1/2, -1/2).
std::array<Vec2, 4> gridCornersUnit();

// Renders the optical image (CV_64FC1 albedo after PSF and pixel aperture) of
// the grid marker seen through `camera` (no distortion) in pose `frame`
// (frame.psf; defocusFocusM must be absent). InvalidArgument if the camera has
// distortion, the quiet zone is not in front of the camera, the grid is
// malformed or a PSF parameter is invalid.
Expected<cv::Mat> renderGridMarkerOptical(const PinholeCamera& camera, const GridMarker& marker,
                                          const OpticalFrame& frame, const RenderSettings& settings = {});

}  // namespace blurmatch::hwsim

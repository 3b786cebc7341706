// Which pixels the session fit sees, and the plateaus the noise is measured on.
//
// Around the marker (inside its quiet zone), every pixel within a band of the
// body's four sides or the circular edge enters with that edge; a pixel within
// reach of two edges (the corners), of an ID dot or of the quiet zone's border
// is left out; the flat plateaus of ink and paper enter subsampled. The band's
// half-width comes from the starting PSF: r + l + 0.71 (pixel) + extraPx.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "estimation/model/forward_model.h"

namespace blurmatch::estimation::model {

struct SelectionOptions {
  double extraPx = 2.5;   // added to the starting PSF's reach (unknown extra blur, start errors)
  int plateauStride = 4;  // keep every n-th plateau pixel along each axis
};

// Noise samples of one plateau: vertical neighbour differences (immune to slow
// gain fields and to horizontal charge sharing between columns).
struct PlateauNoise {
  int pairs = 0;
  double meanDn = 0;
  double varianceDn2 = 0;  // sum of squared differences / (2 pairs)
};

struct FramePixels {
  std::vector<ModelPixel> pixels;  // sigma unset (1)
  PlateauNoise ink, paper;
};

// Selects the pixels of `image` (CV_8UC1/CV_16UC1) for the pose (rvec, tvec)
// and the starting PSF reach `reachPx` (r + l). Pixels at or above full scale
// (clipped) are left out. Empty when the marker is not in front of the camera.
FramePixels selectPixels(const cv::Mat& image, const ModelCamera& cam, const std::array<double, 6>& pose,
                         double reachPx, const SelectionOptions& options = {});

}  // namespace blurmatch::estimation::model

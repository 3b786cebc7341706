// The real marker's photometry in a frame, for the twin and for matching the
// frame's noise: the ink and paper levels and the noise sigma on the flat
// plateaus of the marker (away from every edge by the blur and 1.5 px).
#pragma once

#include <array>
#include <cstdint>

#include <opencv2/core.hpp>

#include "config/status.h"
#include "render/render_types.h"

namespace blurmatch::render {

struct MarkerLevels {
  Photometry levels;        // clipped means of the ink and paper plateaus, DN
  double inkSigma = 0;      // noise sigma on each plateau, DN (from neighbour differences)
  double paperSigma = 0;
  int inkPixels = 0, paperPixels = 0;
};

// Measures the plateaus of the marker whose blur-free corners (marker.md
// order, pixels) are `cornersPx`; `blurRadiusPx` is r + l. The paper plateau is
// the quiet-zone ring, the ink plateau the body away from the disk, the ID slot
// ring and the sides. Unavailable (with the reason) when a plateau has fewer
// than 20 pixels (the blur is too large for the marker's size in the image).
Expected<MarkerLevels> measureMarkerLevels(const cv::Mat& frame, const std::array<cv::Point2d, 4>& cornersPx,
                                           double blurRadiusPx);

// Noise like the frame's, added where the object is: each pixel of the layer
// box inside the frame gets alpha * N(0, sigma(level)), sigma^2 interpolated
// linearly in the level between the ink and the paper plateaus (shot noise is
// linear in the signal), level = premultiplied / alpha. `frame` is CV_32FC1.
void addMatchedNoise(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                     cv::Mat& frame);

}  // namespace blurmatch::render

// The real marker's photometry in a frame, for the twin and for matching the
// frame's noise: the ink and paper levels and the noise sigma on the flat
// plateaus of the marker (away from every edge by the blur and 1.5 px).
#pragma once

#include <array>
#include <cstdint>

#include <opencv2/core.hpp>

#include "config/config.h"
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

// A colour camera's Bayer mosaic: the sites of one channel, as the 2 x 2 block
// at the mosaic's top left repeats, sites[(y & 1) * 2 + (x & 1)].
using SiteMask = std::array<bool, 4>;
// The sites of `channel` (0 R, 1 G, 2 B) under `pattern` (config.h: the pattern
// names the top-left block row by row, BayerRG is R G / G B); every pixel for kNone.
SiteMask bayerSites(BayerPattern pattern, int channel);
inline bool onSite(const SiteMask& sites, int x, int y) { return sites[static_cast<size_t>((y & 1) * 2 + (x & 1))]; }

// The same on one channel's sites of a mosaic: the plateaus' pixels of those
// sites only, the noise from differences between a site and the one two pixels
// to its left (the same channel's nearest in the row).
Expected<MarkerLevels> measureMarkerLevels(const cv::Mat& frame, const std::array<cv::Point2d, 4>& cornersPx,
                                           double blurRadiusPx, const SiteMask& sites);

// Noise like the frame's, added where the object is: each pixel of the layer
// box inside the frame gets alpha * N(0, sigma(level)), sigma^2 interpolated
// linearly in the level between the ink and the paper plateaus (shot noise is
// linear in the signal), level = premultiplied / alpha. `frame` is CV_32FC1.
void addMatchedNoise(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                     cv::Mat& frame);
// The same on the sites of one channel only.
void addMatchedNoise(const cv::Mat& layer, const cv::Rect& layerBox, const MarkerLevels& levels, uint64_t seed,
                     cv::Mat& frame, const SiteMask& sites);

}  // namespace blurmatch::render

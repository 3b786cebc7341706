// The marker printer: the marker of docs/marker.md as printed ("As printed"):
// the white quiet zone (exactly 1.5 s wide), the black body, the white disk and the
// white ID dots, nothing else on the marker's square.
//
//   SVG: written by hand, in millimetres, for printing at any resolution.
//   PNG: 8-bit gray at a given DPI, anti-aliased (pixel = area coverage of white).
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

#include "config/status.h"

namespace blurmatch::marker {

inline constexpr double kMinDpi = 50;
inline constexpr double kMaxDpi = 4800;
inline constexpr int kMaxImageSidePx = 20000;

struct PrintOptions {
  int id = 0;             // 0..255
  double sizeMm = 100;    // s, the side of the black body, > 0
  double dpi = 600;       // PNG only: 50..4800
  bool svgCaption = true; // SVG only: "blurmatch marker id 93, s = 100 mm" below the square
};

// The side in pixels of the PNG: round(1.5 * sizeMm / 25.4 * dpi).
long long imageSidePx(double sizeMm, double dpi);

// Ok, or InvalidArgument saying which value is wrong and the allowed range (id 0..255,
// size > 0, dpi 50..4800; for a PNG also an image side of at most 20000 px).
Status checkPrintOptions(const PrintOptions& options, bool forPng);

// The marker as an 8-bit gray image (0 black, 255 white), imageSidePx() on a side, at
// exactly `dpi`: the body is sizeMm wide when printed at dpi, centred on the image.
// Each pixel is the fraction of its area painted white (supersampled 8 x 8 where an
// edge crosses it). InvalidArgument as checkPrintOptions().
Expected<cv::Mat> renderMarkerPng(const PrintOptions& options);

// The marker as an SVG document in millimetres (width="..mm", viewBox in mm; white
// #ffffff, black #000000). With svgCaption the canvas is taller than the 1.5 s square
// and the caption sits below it. InvalidArgument as checkPrintOptions().
Expected<std::string> renderMarkerSvg(const PrintOptions& options);

// Writes the marker to `out` as PNG or SVG, chosen by the extension (.png, .svg, any
// case); atomically (temporary file + rename). InvalidArgument for another extension or
// bad options, IoError if the file cannot be written.
Status printMarker(const PrintOptions& options, const std::filesystem::path& out);

}  // namespace blurmatch::marker

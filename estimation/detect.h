// Process (A): finds the marker of docs/marker.md in a grayscale frame.
//
// Adaptive (local mean) binarisation, which follows uneven light and puts a
// blurred edge near its midpoint (on a half-resolution copy in frames of 600 px
// and more across, the contour points mapped back to full resolution); contours of the dark regions; convex
// quadrilaterals (approxPolyDP on the hull); each side refined by a line fit to
// the contour points of its middle 70 %; corners from the intersections; ID and
// orientation from the 12 slots sampled through the homography (marker units ->
// image) and marker::decodeSlots. These corners are only a start: the blur moves
// a thresholded edge, process (C) fits the edges themselves.
#pragma once

#include <array>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace blurmatch::estimation {

struct DetectOptions {
  std::optional<int> expectedId;  // frames with another ID get "wrong_id"
  double minSidePx = 40.0;        // a marker side shorter than this: "too_small"
  double saturationLevel = 255.0; // the full-scale value (pixel >= it: clipped)
};

struct Detection {
  // "ok", "no_marker", "wrong_id", "partial", "too_small", "saturated", "unreadable".
  std::string status = "no_marker";
  std::string message;
  int markerId = -1;
  // Corners in marker.md's order (0 top-left, 1 top-right, 2 bottom-right,
  // 3 bottom-left), image pixels, pixel centres at integer coordinates.
  std::array<cv::Point2d, 4> cornersPx{};
  cv::Matx33d markerToImage = cv::Matx33d::eye();  // homography, marker units (side 1) -> pixels
  double inkLevel = 0, paperLevel = 0;             // rough levels from the slot samples
};

// Never throws; every failure is a status with a message. `image` is CV_8UC1 or
// CV_16UC1 (anything else: "unreadable").
Detection detectMarker(const cv::Mat& image, const DetectOptions& options);

// Maps marker units (side 1) through a homography.
cv::Point2d applyHomography(const cv::Matx33d& h, double x, double y);

// The homography (marker units, side 1 -> pixels) through four corners in
// marker.md's order.
cv::Matx33d markerHomography(const std::array<cv::Point2d, 4>& cornersPx);

// Stage A's image operations (8-bit images), each what an OpenCV call gives,
// pixel for pixel (tests/unit/test_estimation_detect.cpp), in loops the
// compiler vectorises:
// - a half-resolution copy, each pixel the rounded mean of a 2 x 2 block:
//   cv::resize(src, dst, size / 2, 0, 0, INTER_AREA) (which it calls for odd sizes);
// - 255 where a pixel is at least `offset` grey levels below the mean of its
//   block x block neighbourhood (borders replicated), else 0:
//   cv::adaptiveThreshold(src, dst, 255, ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY_INV,
//   block, offset), whose comparison goes through a table one pixel at a time
//   (two fifths of its time here).
// - the convex hull of a closed chain of pixels (findContours' CHAIN_APPROX_NONE
//   outline): cv::convexHull(contour, hull), point for point, from the chain's
//   corners alone (a point between two equal steps lies on a straight run and
//   is never a hull vertex), a fraction of the points to sort.
cv::Mat halfResolution(const cv::Mat& src);
cv::Mat darkerThanSurround(const cv::Mat& src, int block, int offset);
void convexHullOfContour(const std::vector<cv::Point>& contour, std::vector<cv::Point>& hull);

}  // namespace blurmatch::estimation

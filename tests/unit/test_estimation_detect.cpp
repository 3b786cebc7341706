// Stage A's own image operations against the OpenCV calls they stand for,
// pixel for pixel, on random images with clipped regions and odd sizes, and
// the convex hull against OpenCV's on random outlines.
#include "estimation/detect.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace blurmatch::estimation {
namespace {

cv::Mat randomImage(int cols, int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> grey(0, 255);
  cv::Mat img(rows, cols, CV_8UC1);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) img.at<uint8_t>(y, x) = static_cast<uint8_t>(grey(rng));
  // Clipped stretches at both ends (where a saturating shortcut would differ).
  img(cv::Rect(0, 0, cols / 3, rows / 3)).setTo(0);
  img(cv::Rect(cols / 2, rows / 2, cols / 3, rows / 3)).setTo(255);
  cv::GaussianBlur(img(cv::Rect(0, rows / 2, cols / 2, rows / 2)), img(cv::Rect(0, rows / 2, cols / 2, rows / 2)),
                   cv::Size(0, 0), 3.0);
  return img;
}

TEST(Detect, HalfResolutionIsOpenCvsAreaResize) {
  for (const auto& [cols, rows] : {std::pair{1024, 768}, std::pair{640, 480}, std::pair{641, 479}, std::pair{6, 4}}) {
    const cv::Mat img = randomImage(cols, rows, 20261221u + cols);
    cv::Mat ref;
    cv::resize(img, ref, cv::Size(cols / 2, rows / 2), 0, 0, cv::INTER_AREA);
    const cv::Mat ours = halfResolution(img);
    ASSERT_EQ(ours.size(), ref.size()) << cols << "x" << rows;
    EXPECT_EQ(cv::countNonZero(ours != ref), 0) << cols << "x" << rows;
  }
}

TEST(Detect, DarkerThanSurroundIsOpenCvsAdaptiveThreshold) {
  for (const auto& [cols, rows] : {std::pair{512, 384}, std::pair{321, 240}, std::pair{40, 30}}) {
    const cv::Mat img = randomImage(cols, rows, 7u + rows);
    for (int block : {3, 15, 49}) {
      for (int offset : {0, 5, 12}) {
        cv::Mat ref;
        cv::adaptiveThreshold(img, ref, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block, offset);
        const cv::Mat ours = darkerThanSurround(img, block, offset);
        EXPECT_EQ(cv::countNonZero(ours != ref), 0) << cols << "x" << rows << " block " << block << " offset " << offset;
      }
    }
  }
}

// Every outline findContours traces in random blobs (disks, squares turned
// by any angle, single pixels, one-pixel lines that the chain runs along and
// back): the hull from the chain's corners is cv::convexHull's, point for
// point and in its order.
TEST(Detect, ConvexHullOfContourIsOpenCvsConvexHull) {
  std::mt19937 rng(20261221u);
  std::uniform_int_distribution<int> u(0, 79);
  std::uniform_real_distribution<float> angle(0.0f, 90.0f);
  int contours = 0, reduced = 0;
  for (int trial = 0; trial < 500; ++trial) {
    cv::Mat bin = cv::Mat::zeros(80, 80, CV_8UC1);
    for (int k = 0; k < 4; ++k) cv::circle(bin, {u(rng), u(rng)}, 1 + u(rng) % 15, 255, cv::FILLED);
    cv::Point2f box[4];
    cv::RotatedRect({float(u(rng)), float(u(rng))}, {10.0f + u(rng) / 2, 8.0f + u(rng) / 3}, angle(rng)).points(box);
    std::vector<cv::Point> quad;
    for (const auto& p : box) quad.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::fillConvexPoly(bin, quad, 255);
    cv::line(bin, {u(rng), u(rng)}, {u(rng), u(rng)}, 255, 1);
    for (int k = 0; k < 30; ++k) bin.at<uint8_t>(u(rng), u(rng)) ^= 255;
    std::vector<std::vector<cv::Point>> found;
    cv::findContours(bin, found, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
    for (const auto& c : found) {
      std::vector<cv::Point> ref, ours;
      cv::convexHull(c, ref);
      convexHullOfContour(c, ours);
      ASSERT_EQ(ours, ref) << "trial " << trial << ", a contour of " << c.size() << " points";
      ++contours;
      std::vector<cv::Point> simple;
      cv::approxPolyDP(c, simple, 0.0, true);
      reduced += simple.size() < c.size() ? 1 : 0;
    }
  }
  EXPECT_GT(contours, 5000);
  EXPECT_GT(reduced, 1000);  // outlines with straight runs, where the corners are fewer
}

}  // namespace
}  // namespace blurmatch::estimation

// The printed PNG, read back: every ID and its orientation decode by sampling the slots.
#include "marker/printer.h"

#include <bit>
#include <cmath>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "marker/marker_spec.h"
#include "tests/support/test_support.h"

namespace blurmatch::marker {
namespace {

using ::testing::HasSubstr;

constexpr double kSizeMm = 20;
constexpr double kDpi = 150;

// Marker units (of s) per pixel, and a marker point's pixel (column, row) in an image of side n.
double unitsPerPx(double sizeMm, double dpi) { return 25.4 / (dpi * sizeMm); }
cv::Point pixelOf(Point2 p, int n, double upp) {
  const double col = n / 2.0 + p.x / upp - 0.5;
  const double row = n / 2.0 - p.y / upp - 0.5;  // marker y up, image rows down
  return {static_cast<int>(std::lround(col)), static_cast<int>(std::lround(row))};
}

// The 12 slots as seen in the image (observer slot k at 15 + 30 k degrees), thresholded at mid-grey.
std::array<bool, kSlotCount> sampleSlots(const cv::Mat& image, double upp) {
  std::array<bool, kSlotCount> slots{};
  for (int k = 0; k < kSlotCount; ++k) {
    cv::Point px = pixelOf(slotCentre(k), image.cols, upp);
    slots[static_cast<size_t>(k)] = image.at<uint8_t>(px) >= 128;
  }
  return slots;
}

TEST(MarkerPrinterPng, EveryIdAndOrientationDecodesFromThePrintedFile) {
  test::TempDir dir;
  const double upp = unitsPerPx(kSizeMm, kDpi);
  for (int id = 0; id <= kMaxId; ++id) {
    SCOPED_TRACE("id " + std::to_string(id));
    const auto path = dir / ("marker" + std::to_string(id) + ".png");
    PrintOptions options;
    options.id = id;
    options.sizeMm = kSizeMm;
    options.dpi = kDpi;
    ASSERT_TRUE(printMarker(options, path).isOk());
    auto image = readPngGray(path);
    ASSERT_TRUE(image) << image.status().toString();
    ASSERT_EQ(image->type(), CV_8UC1);
    ASSERT_EQ(image->cols, 177);  // round(1.5 * 20 / 25.4 * 150) = round(177.17)
    ASSERT_EQ(image->rows, 177);

    const auto slots = sampleSlots(*image, upp);
    EXPECT_TRUE(slots[0]) << "slot 0 is always white";
    EXPECT_FALSE(slots[3]);
    EXPECT_FALSE(slots[6]);
    EXPECT_FALSE(slots[9]);
    auto decoded = decodeSlots(slots);
    ASSERT_TRUE(decoded.has_value());
    EXPECT_EQ(decoded->id, id);
    EXPECT_EQ(decoded->quarterTurns, 0);

    // Rotating the printed image rotates the slot pattern: a counter-clockwise quarter
    // turn of the image is one quarter turn CCW in marker coordinates.
    const std::pair<cv::RotateFlags, int> rotations[] = {
        {cv::ROTATE_90_COUNTERCLOCKWISE, 1}, {cv::ROTATE_180, 2}, {cv::ROTATE_90_CLOCKWISE, 3}};
    for (const auto& [flag, quarterTurns] : rotations) {
      cv::Mat rotated;
      cv::rotate(*image, rotated, flag);
      auto r = decodeSlots(sampleSlots(rotated, upp));
      ASSERT_TRUE(r.has_value()) << "rotation " << quarterTurns;
      EXPECT_EQ(r->id, id) << "rotation " << quarterTurns;
      EXPECT_EQ(r->quarterTurns, quarterTurns);
    }
  }
}

TEST(MarkerPrinterPng, RegionsAreWhereTheSpecPutsThem) {
  PrintOptions options;
  options.id = 0;
  options.sizeMm = 30;
  options.dpi = 300;
  auto image = renderMarkerPng(options);
  ASSERT_TRUE(image);
  const int n = image->cols;
  EXPECT_EQ(n, 531);  // round(1.5 * 30 / 25.4 * 300) = round(531.496)
  const double upp = unitsPerPx(30, 300);
  auto at = [&](double x, double y) { return image->at<uint8_t>(pixelOf({x, y}, n, upp)); };
  EXPECT_EQ(at(0, 0), 255);         // disk
  EXPECT_EQ(at(0, 0.3), 0);         // body, between disk and slot circle
  EXPECT_EQ(at(0.45, -0.45), 0);    // body corner region
  EXPECT_EQ(at(0.7, 0.7), 255);     // quiet zone
  EXPECT_EQ(at(-0.6, 0), 255);      // quiet zone, left of the body
  EXPECT_EQ(at(0.0, 0.38), 0);      // between slots 2 and 3: no dot at 90 degrees
  EXPECT_EQ(at(slotCentre(0).x, slotCentre(0).y), 255);
  EXPECT_EQ(at(slotCentre(1).x, slotCentre(1).y), 0);  // id 0: no bits set
}

TEST(MarkerPrinterPng, PixelsAreAreaCoverage) {
  for (int id : {0, 93, 255}) {
    PrintOptions options;
    options.id = id;
    options.sizeMm = 25;
    options.dpi = 200;
    auto image = renderMarkerPng(options);
    ASSERT_TRUE(image);
    const double upp = unitsPerPx(options.sizeMm, options.dpi);
    double black = 0;
    int partial = 0;
    for (int r = 0; r < image->rows; ++r)
      for (int c = 0; c < image->cols; ++c) {
        const int v = image->at<uint8_t>(r, c);
        black += (255 - v) / 255.0;
        if (v > 0 && v < 255) ++partial;
      }
    const int dots = 1 + std::popcount(static_cast<unsigned>(id));
    const double expected = 1.0 - std::numbers::pi * kDiskRadius * kDiskRadius -
                            dots * std::numbers::pi * kDotRadius * kDotRadius;  // in s^2
    EXPECT_NEAR(black * upp * upp, expected, 2e-3 * expected) << "id " << id;
    EXPECT_GT(partial, 100) << "edges are anti-aliased";

    // The body's width along a row above the dots (y = 0.45 s) is s, to within the 8 x 8
    // supersampling's quantisation (1/16 px at each of the two edges).
    const int row = pixelOf({0, 0.45}, image->cols, upp).y;
    double widthPx = 0;
    for (int c = 0; c < image->cols; ++c) widthPx += (255 - image->at<uint8_t>(row, c)) / 255.0;
    EXPECT_NEAR(widthPx, 1.0 / upp, 0.13);
  }
}

TEST(MarkerPrinterPng, SideFollowsSizeAndDpi) {
  EXPECT_EQ(imageSidePx(100, 600), 3543);  // 1.5 * 100 / 25.4 * 600 = 3543.3
  EXPECT_EQ(imageSidePx(20, 150), 177);
  PrintOptions options;
  options.id = 7;
  options.sizeMm = 10;
  options.dpi = 254;
  auto image = renderMarkerPng(options);
  ASSERT_TRUE(image);
  EXPECT_EQ(image->cols, 150);
}

TEST(MarkerPrinterPng, BadOptionsAreRefusedWithTheirRange) {
  PrintOptions o;
  o.id = 256;
  EXPECT_THAT(checkPrintOptions(o, true).message(), HasSubstr("id 256 is out of range [0, 255]"));
  o.id = -1;
  EXPECT_EQ(checkPrintOptions(o, true).code(), StatusCode::kInvalidArgument);
  o.id = 1;
  o.sizeMm = 0;
  EXPECT_THAT(checkPrintOptions(o, false).message(), HasSubstr("positive"));
  o.sizeMm = std::nan("");
  EXPECT_FALSE(checkPrintOptions(o, false).isOk());
  o.sizeMm = 100;
  o.dpi = 49;
  EXPECT_THAT(checkPrintOptions(o, true).message(), HasSubstr("out of range [50, 4800]"));
  EXPECT_TRUE(checkPrintOptions(o, false).isOk()) << "the dpi does not matter to an SVG";
  o.dpi = 4800;
  EXPECT_THAT(checkPrintOptions(o, true).message(), HasSubstr("over the limit of 20000 px"));
  EXPECT_FALSE(renderMarkerPng(o).hasValue());
  test::TempDir dir;
  o.dpi = 300;
  Status s = printMarker(o, dir / "marker.jpg");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr(".png or .svg"));
  EXPECT_TRUE(printMarker(o, dir / "MARKER.PNG").isOk());
}

}  // namespace
}  // namespace blurmatch::marker

// The CPU compositor's cost bound and the contact sheet's size: a frame whose
// rasterising would take minutes is refused before it is drawn (unless forced),
// and contact.png stays small whatever the frames' shape or count.
#include <numbers>

#include <gtest/gtest.h>

#include "render/compositor.h"
#include "render/cpu_compositor.h"
#include "render/prepared_object.h"

namespace blurmatch::render {
namespace {

const RenderCamera kCam{640, 480, 800.0, 800.0, 319.5, 239.5, {}};
const MarkerPose kFrontal{{std::numbers::pi, 0, 0}, {0.0, 0.0, 0.6}, 0.1};  // 133 px per marker unit

// `count` flat triangles each covering the whole frame (and beyond).
VirtualObject frameFillingTriangles(int count) {
  VirtualObject o;
  o.name = "filling";
  for (int k = 0; k < count; ++k) {
    Primitive p;
    p.shape = Shape::kTriangle;
    p.origin = cv::Vec3d(-6, -6, 0.001 * k);
    p.edgeS = cv::Vec3d(24, 0, 0);
    p.edgeT = cv::Vec3d(0, 24, 0);
    o.primitives.push_back(p);
  }
  return o;
}

TEST(RenderBounds, CostOfFrameFillingTrianglesIsEstimatedFromTheirBoxes) {
  auto prepared = prepareObject(frameFillingTriangles(1024), kCam, kFrontal, Photometry{20, 220}, 0);
  ASSERT_TRUE(prepared.hasValue()) << prepared.status().message();
  const CpuRasterCost c = estimateRasteriseCpu(*prepared, 16);
  EXPECT_EQ(c.primitives, static_cast<int>(prepared->primitives.size()));
  // Each covers the frame: about 640 x 480 px of the layer each.
  EXPECT_GT(c.coveredPixels, 0.9 * 640 * 480 * c.primitives);
  EXPECT_DOUBLE_EQ(c.samples, c.coveredPixels * 256);
  EXPECT_GT(c.seconds, kMaxCpuCompositeSeconds);
  // The twin at the default 4 samples is far within.
  auto twin = prepareObject(makeTwin(1.6, 0, 7), kCam, kFrontal, Photometry{20, 220}, 0);
  ASSERT_TRUE(twin.hasValue());
  EXPECT_LT(estimateRasteriseCpu(*twin, 4).seconds, 0.1 * kMaxCpuCompositeSeconds);
}

TEST(RenderBounds, CpuCompositeRefusesBeyondTheBoundNamingWhatDrivesIt) {
  const cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(90));
  MarkerLevels levels;
  levels.levels = {20, 220};
  CompositeRequest req{kCam, kFrontal, {PsfKind::kExact, 0, 0, 0}, levels};
  CompositeOptions opt;
  opt.samplesPerPx = 16;
  auto out = compositeFrame(frame, 255, frameFillingTriangles(1024), req, opt, nullptr);
  ASSERT_FALSE(out.hasValue()) << "a frame of minutes was drawn";
  const std::string m = out.status().message();
  EXPECT_NE(m.find("primitives x 16x16 samples"), std::string::npos) << m;
  EXPECT_NE(m.find("s of CPU"), std::string::npos) << m;
  EXPECT_NE(m.find("--force"), std::string::npos) << m;
  // One of them is drawn (the bound is on the cost, not the count).
  opt.samplesPerPx = 4;
  auto few = compositeFrame(frame, 255, frameFillingTriangles(1), req, opt, nullptr);
  EXPECT_TRUE(few.hasValue()) << few.status().message();
}

TEST(RenderBounds, ContactSheetOfAnExtremeAspectIsSmall) {
  // A valid 4 x 32768 frame: its thumbnail fits a 32 x 32 box (1 x 32), not 32 x 262144.
  const std::vector<cv::Mat> tall{cv::Mat(32768, 4, CV_16UC1, cv::Scalar(4095))};
  const cv::Mat sheet = contactSheet(tall, 4095, 4, 32);
  EXPECT_EQ(sheet.type(), CV_8UC1);
  EXPECT_LE(sheet.rows, 32 + 8);
  EXPECT_LE(sheet.cols, 32 + 8);
  EXPECT_EQ(contactThumbnailSize({4, 32768}, 320), cv::Size(1, 320));
  EXPECT_EQ(contactThumbnailSize({32768, 4}, 320), cv::Size(320, 1));
  const cv::Mat thumb = contactThumbnail(tall[0], 4095, 320);
  EXPECT_EQ(thumb.size(), cv::Size(1, 320));
  EXPECT_EQ(thumb.at<uint8_t>(100, 0), 255);
}

TEST(RenderBounds, ContactSheetShowsABoundedNumberOfFrames) {
  const std::vector<cv::Mat> many(200, cv::Mat(16, 16, CV_8UC1, cv::Scalar(200)));
  const cv::Mat sheet = contactSheet(many, 255, 4, 16);
  const int rows = static_cast<int>((kContactSheetMaxFrames + 3) / 4);
  EXPECT_EQ(sheet.rows, rows * (16 + 4) + 4);
  EXPECT_EQ(sheet.cols, 4 * (16 + 4) + 4);
  // Which frames: kContactSheetMaxFrames of 12,504, the first among them, spread evenly.
  const size_t n = 12504;
  size_t shown = 0, last = 0;
  for (size_t i = 0; i < n; ++i)
    if (onContactSheet(i, n)) {
      if (shown > 0) {
        EXPECT_GE(i - last, n / kContactSheetMaxFrames);
        EXPECT_LE(i - last, n / kContactSheetMaxFrames + 1);
      }
      last = i;
      ++shown;
    }
  EXPECT_EQ(shown, kContactSheetMaxFrames);
  EXPECT_TRUE(onContactSheet(0, n));
  for (size_t i = 0; i < 10; ++i) EXPECT_TRUE(onContactSheet(i, 10));
}

}  // namespace
}  // namespace blurmatch::render

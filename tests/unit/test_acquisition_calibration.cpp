// Intrinsics from OpenCV calibration YAML and ROS camera_info.
#include <gtest/gtest.h>

#include "acquisition/calibration.h"
#include "tests/support/test_support.h"

namespace blurmatch::acquisition {
namespace {

TEST(Calibration, ReadsOpenCvYaml) {
  test::TempDir dir;
  test::writeText(dir / "cal.yaml",
                  "%YAML:1.0\n---\nimage_width: 1024\nimage_height: 768\n"
                  "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                  "   data: [ 1100., 0., 511.5, 0., 1101., 383.5, 0., 0., 1. ]\n"
                  "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                  "   data: [ -0.1, 0.01, 0.001, -0.002, 0.0003 ]\n");
  auto k = loadIntrinsics(dir / "cal.yaml", 1024, 768);
  ASSERT_TRUE(k.hasValue()) << k.status().message();
  EXPECT_DOUBLE_EQ(k->fx, 1100.0);
  EXPECT_DOUBLE_EQ(k->fy, 1101.0);
  EXPECT_DOUBLE_EQ(k->cx, 511.5);
  EXPECT_DOUBLE_EQ(k->cy, 383.5);
  EXPECT_DOUBLE_EQ(k->distortion[0], -0.1);
  EXPECT_DOUBLE_EQ(k->distortion[4], 0.0003);
}

TEST(Calibration, ReadsRosCameraInfo) {
  test::TempDir dir;
  test::writeText(dir / "ros.yaml",
                  "image_width: 640\nimage_height: 480\ncamera_name: cam\n"
                  "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [800, 0, 319.5, 0, 800, 239.5, 0, 0, 1]\n"
                  "distortion_model: plumb_bob\n"
                  "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.01, 0, 0, 0, 0]\n"
                  "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n");
  auto k = loadIntrinsics(dir / "ros.yaml", 640, 480);
  ASSERT_TRUE(k.hasValue()) << k.status().message();
  EXPECT_DOUBLE_EQ(k->fx, 800.0);
  EXPECT_DOUBLE_EQ(k->cy, 239.5);
  EXPECT_DOUBLE_EQ(k->distortion[0], 0.01);
}

TEST(Calibration, SizeMismatchAndBadFilesAreErrors) {
  test::TempDir dir;
  test::writeText(dir / "ros.yaml",
                  "image_width: 640\nimage_height: 480\n"
                  "camera_matrix: {rows: 3, cols: 3, data: [800, 0, 319.5, 0, 800, 239.5, 0, 0, 1]}\n");
  auto k = loadIntrinsics(dir / "ros.yaml", 1024, 768);
  ASSERT_FALSE(k.hasValue());
  EXPECT_NE(k.status().message().find("640x480"), std::string::npos) << k.status().message();
  test::writeText(dir / "bad.yaml", "camera_matrix: {data: [1, 2, 3]}\n");
  auto b = loadIntrinsics(dir / "bad.yaml");
  ASSERT_FALSE(b.hasValue());
  EXPECT_NE(b.status().message().find("3x3"), std::string::npos) << b.status().message();
  EXPECT_EQ(loadIntrinsics(dir / "none.yaml").status().code(), StatusCode::kNotFound);
  test::writeText(dir / "fish.yaml",
                  "camera_matrix: {data: [800, 0, 1, 0, 800, 1, 0, 0, 1]}\ndistortion_model: equidistant\n"
                  "distortion_coefficients: {data: [0, 0, 0, 0]}\n");
  EXPECT_EQ(loadIntrinsics(dir / "fish.yaml").status().code(), StatusCode::kUnsupported);
}

}  // namespace
}  // namespace blurmatch::acquisition

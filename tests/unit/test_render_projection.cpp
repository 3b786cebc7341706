// The OpenCV -> GL projection: every point lands where cv::projectPoints puts it.
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "render/projection.h"

namespace blurmatch::render {
namespace {

TEST(RenderProjection, MatchesProjectPointsToAHundredthOfAPixel) {
  std::mt19937 rng(0);
  std::uniform_real_distribution<double> xy(-0.3, 0.3), z(0.3, 2.0);
  const RenderCamera cam{1024, 768, 1100.0, 1080.0, 511.5, 383.5, {}};
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  for (const cv::Rect box : {cv::Rect(0, 0, 1024, 768), cv::Rect(100, 37, 300, 211), cv::Rect(-20, -15, 90, 64)}) {
    for (int S : {1, 4, 7}) {
      const cv::Matx44d P = glProjection(cam, box, S, 0.1, 10.0);
      std::vector<cv::Point3d> pts;
      for (int i = 0; i < 200; ++i) pts.emplace_back(xy(rng), xy(rng), z(rng));
      std::vector<cv::Point2d> expected;
      cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cv::noArray(), expected);
      for (size_t i = 0; i < pts.size(); ++i) {
        const cv::Point2d got = pixelFromClip(P, box, S, cv::Vec3d(pts[i].x, pts[i].y, pts[i].z));
        EXPECT_NEAR(got.x, expected[i].x, 0.01) << "box " << box << " S " << S;
        EXPECT_NEAR(got.y, expected[i].y, 0.01);
      }
    }
  }
}

TEST(RenderProjection, PixelCentresAreAtIntegerCoordinates) {
  // The centre of window sample 0 with S = 1 is the centre of the box's first pixel.
  const RenderCamera cam{640, 480, 800.0, 800.0, 319.5, 239.5, {}};
  const cv::Rect box(10, 20, 100, 50);
  const cv::Matx44d P = glProjection(cam, box, 1, 0.1, 10.0);
  // The point on the ray through pixel (10, 20) at depth 1.
  const cv::Vec3d q((10 - cam.cx) / cam.fx, (20 - cam.cy) / cam.fy, 1.0);
  const cv::Vec4d clip = P * cv::Vec4d(q[0], q[1], q[2], 1.0);
  const double xw = (clip[0] / clip[3] + 1) * 0.5 * box.width, yw = (clip[1] / clip[3] + 1) * 0.5 * box.height;
  EXPECT_NEAR(xw, 0.5, 1e-9);  // GL's first fragment centre
  EXPECT_NEAR(yw, 0.5, 1e-9);
  // Depth: near -> -1, far -> +1.
  const cv::Vec4d n = P * cv::Vec4d(0, 0, 0.1, 1), f = P * cv::Vec4d(0, 0, 10.0, 1);
  EXPECT_NEAR(n[2] / n[3], -1.0, 1e-9);
  EXPECT_NEAR(f[2] / f[3], 1.0, 1e-9);
}

TEST(RenderProjection, ColumnMajorForGl) {
  cv::Matx44d m;
  for (int i = 0; i < 16; ++i) m.val[i] = i;
  const auto c = toColumnMajor(m);
  EXPECT_EQ(c[1], 4.0f);  // column 0, row 1
  EXPECT_EQ(c[4], 1.0f);  // column 1, row 0
}

}  // namespace
}  // namespace blurmatch::render

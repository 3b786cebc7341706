// Virtual objects: the twin is marker.md's marker, the cube shows only its
// front faces, OBJ files read or fail naming the file and line.
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "marker/marker_spec.h"
#include "render/objects.h"

namespace blurmatch::render {
namespace {

TEST(RenderObjects, TwinPaintsTheMarkerOfTheSpec) {
  const VirtualObject twin = makeTwin(1.6, 0.0, 93);
  ASSERT_EQ(twin.primitives.size(), 1u);
  const Primitive& p = twin.primitives[0];
  std::mt19937 rng(0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 20000; ++i) {
    const double s = u(rng), t = u(rng);
    double level = 0;
    ASSERT_TRUE(shadeSample(p, 93, 10.0, 200.0, s, t, level));
    // The twin's point in marker units relative to its own centre.
    const cv::Vec3d q = p.origin + s * p.edgeS + t * p.edgeT - cv::Vec3d(1.6, 0, 0);
    const bool white = marker::paintAt(93, q[0], q[1]) == marker::Paint::kWhite;
    EXPECT_EQ(level, white ? 200.0 : 10.0) << q;
  }
  double level = 0;
  EXPECT_FALSE(shadeSample(p, 93, 10, 200, 1.01, 0.5, level));
  EXPECT_FALSE(shadeSample(p, 93, 10, 200, 0.5, -0.01, level));
}

TEST(RenderObjects, ObjectSpecs) {
  auto twin = makeObject("twin", 7);
  ASSERT_TRUE(twin.hasValue());
  EXPECT_EQ(twin->twinId, 7);
  EXPECT_NEAR(twin->primitives[0].origin[0], 1.6 - 0.75, 1e-12);  // the default offset 1.6, 0
  auto moved = makeObject("twin:-2,0.5", 7);
  ASSERT_TRUE(moved.hasValue());
  EXPECT_NEAR(moved->primitives[0].origin[0], -2.75, 1e-12);
  EXPECT_NEAR(moved->primitives[0].origin[1], -0.25, 1e-12);
  auto cube = makeObject("cube:0,0", 7);
  ASSERT_TRUE(cube.hasValue());
  EXPECT_EQ(cube->primitives.size(), 6u);
  for (const char* bad : {"sphere", "twin:1", "twin:a,b", "cube:1,2,3"}) {
    auto o = makeObject(bad, 7);
    ASSERT_FALSE(o.hasValue()) << bad;
    EXPECT_NE(o.status().message().find(bad), std::string::npos) << o.status().message();
  }
}

TEST(RenderObjects, CubeFacesPointOutwards) {
  const VirtualObject cube = makeCube(0, 0);
  for (const Primitive& p : cube.primitives) {
    const cv::Vec3d centre = p.origin + 0.5 * p.edgeS + 0.5 * p.edgeT - cv::Vec3d(0, 0, 0.5);
    EXPECT_GT(p.edgeS.cross(p.edgeT).dot(centre), 0.0);
  }
}

TEST(RenderObjects, ViewDropsTheCubesBackFaces) {
  VirtualObject cube = makeCube(0, 0);
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(std::numbers::pi, 0, 0), R);  // the marker faces the camera
  prepareForView(cube, R, cv::Vec3d(0, 0, 0.6), 0.1);
  // From straight above the centre only the top is in front; the sides are edge-on or away.
  ASSERT_EQ(cube.primitives.size(), 1u);
  EXPECT_GT(cube.primitives[0].origin[2], 0.5);  // the top face (z = 1)
  EXPECT_GT(cube.primitives[0].shade, 0.35);
  VirtualObject side = makeCube(3, 0);  // off to +x: its -x side is seen too
  prepareForView(side, R, cv::Vec3d(0, 0, 0.6), 0.1);
  EXPECT_EQ(side.primitives.size(), 2u);
}

TEST(RenderObjects, ObjReadsTrianglesAndQuads) {
  const std::string text =
      "# a unit square and a triangle\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
      "vt 0 0\n"
      "f 1/1 2/1 3/1 4/1\n"
      "f -4 -3 -1\n";
  auto o = parseObj(text, "square.obj");
  ASSERT_TRUE(o.hasValue()) << o.status().message();
  EXPECT_EQ(o->primitives.size(), 3u);
  EXPECT_EQ(o->primitives[0].shape, Shape::kTriangle);
}

TEST(RenderObjects, ObjErrorsNameTheFileAndLine) {
  struct Case {
    const char* text;
    const char* expect;
  };
  for (const Case& c : {Case{"v 0 0 0\nv 1 0\n", "bad.obj line 2"}, Case{"v 0 0 0\nv 1 0 0\nf 1 2 3\n", "bad.obj line 3"},
                        Case{"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nv 2 2 2\nf 1 2 3 4 5\n", "bad.obj line 6"},
                        Case{"v 0 0 0\n", "no face"}}) {
    auto o = parseObj(c.text, "bad.obj");
    ASSERT_FALSE(o.hasValue());
    EXPECT_EQ(o.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(o.status().message().find(c.expect), std::string::npos) << o.status().message();
  }
  auto missing = loadObj("/nonexistent/thing.obj");
  ASSERT_FALSE(missing.hasValue());
  EXPECT_NE(missing.status().message().find("thing.obj"), std::string::npos);
}

}  // namespace
}  // namespace blurmatch::render

// Colour objects in the renderer: the OBJ's materials (MTL Kd, map_Kd), hostile
// material input refused with the file and line, the texture lookup, the
// channel's albedo in the shade, a Bayer pattern's sites, and the Bayer
// compositor drawing each channel at its own sites only.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "config/config.h"
#include "config/files.h"
#include "render/compositor.h"
#include "render/frame_levels.h"
#include "render/objects.h"
#include "render/prepared_object.h"
#include "tests/support/test_support.h"

namespace blurmatch::render {
namespace {

namespace fs = std::filesystem;

// An MTL reader over texts given here (no files).
MtlReader fromTexts(std::map<std::string, std::string> files) {
  return [files](const std::string& name, const std::string& where) -> Expected<MaterialLibrary> {
    auto it = files.find(name);
    if (it == files.end()) return notFound(where + ": no " + name);
    return parseMtl(it->second, name, nullptr);
  };
}

const char* kQuad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";

TEST(RenderColour, MaterialsColourTheFacesThatFollowTheirUsemtl) {
  const std::string obj = std::string("mtllib m.mtl\n") + kQuad + "f 1 2 3\nusemtl red\nf 1 3 4\n";
  auto o = parseObj(obj, "o.obj", fromTexts({{"m.mtl", "newmtl red\nKd 0.9 0.2 0.1\n"}}));
  ASSERT_TRUE(o.hasValue()) << o.status().message();
  ASSERT_EQ(o->primitives.size(), 2u);
  EXPECT_TRUE(o->primitives[0].white());
  EXPECT_EQ(o->primitives[1].albedo, cv::Vec3d(0.9, 0.2, 0.1));
  EXPECT_TRUE(o->coloured());
  // Without a reader (the text alone, as the fuzz harness reads it): white.
  auto plain = parseObj(obj, "o.obj");
  ASSERT_TRUE(plain.hasValue());
  EXPECT_FALSE(plain->coloured());
}

TEST(RenderColour, HostileMaterialInputNamesTheFileAndLine) {
  struct Case {
    std::string obj, mtl, expect;
  };
  const std::vector<Case> cases = {
      {std::string("mtllib m.mtl\n") + kQuad + "usemtl nosuch\nf 1 2 3\n", "newmtl a\n", "o.obj line 10: usemtl \"nosuch\""},
      {"mtllib m.mtl\nf 1 2 3\n", "newmtl a\nKd 1.5 0 0\n", "m.mtl line 2: expected `Kd r g b`"},
      {"mtllib m.mtl\nf 1 2 3\n", "Kd 1 1 1\n", "m.mtl line 1: Kd before any newmtl"},
      {"mtllib m.mtl\nf 1 2 3\n", "newmtl a\nnewmtl a\n", "m.mtl line 2: material \"a\" defined twice"},
      {"mtllib m.mtl\nf 1 2 3\n", "newmtl a\nKd nan 0 0\n", "m.mtl line 2"},
      {"mtllib m.mtl\nf 1 2 3\n", "newmtl a\nKd 0 0 0 7\n", "m.mtl line 2"},

      {std::string(kQuad) + "vt 1 nan\n", "", "o.obj line 9: expected `vt u [v]`"},
      {"mtllib other.mtl\n", "", "o.obj line 1: no other.mtl"},
  };
  for (const Case& c : cases) {
    auto o = parseObj(c.obj, "o.obj", fromTexts({{"m.mtl", c.mtl}}));
    ASSERT_FALSE(o.hasValue()) << c.obj;
    EXPECT_NE(o.status().message().find(c.expect), std::string::npos) << o.status().message();
  }
  // A textured material needs texture coordinates on its faces.
  auto lib = [](const std::string&, const std::string&) -> Expected<MaterialLibrary> {
    MaterialLibrary l;
    l.textures.push_back(Texture(2, 2, CV_32FC3, cv::Scalar(1, 1, 1)));
    l.materials["t"] = ObjMaterial{{1, 1, 1}, 0};
    return l;
  };
  auto o = parseObj(std::string("mtllib x.mtl\n") + kQuad + "usemtl t\nf 1 2 3\n", "o.obj", lib);
  ASSERT_FALSE(o.hasValue());
  EXPECT_NE(o.status().message().find("o.obj line 11: the material has a texture"), std::string::npos)
      << o.status().message();
  // Its texture coordinates must be defined; under a material without a texture
  // they are ignored, as before materials existed.
  o = parseObj(std::string("mtllib x.mtl\n") + kQuad + "usemtl t\nf 1/9 2/1 3/1\n", "o.obj", lib);
  ASSERT_FALSE(o.hasValue());
  EXPECT_NE(o.status().message().find("o.obj line 11: texture coordinate index in \"1/9\""), std::string::npos)
      << o.status().message();
  EXPECT_TRUE(parseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/7/7 2/7/7 3/7/7\n", "o.obj", lib).hasValue());
  // More materials than the bound.
  std::string many;
  for (int i = 0; i <= kMaxObjMaterials; ++i) many += "newmtl m" + std::to_string(i) + "\n";
  auto m = parseMtl(many, "many.mtl", nullptr);
  ASSERT_FALSE(m.hasValue());
  EXPECT_NE(m.status().message().find("many.mtl line " + std::to_string(kMaxObjMaterials + 1)), std::string::npos);
}

TEST(RenderColour, LoadObjReadsTheShippedGridCubeAndRefusesPathsOutsideItsFolder) {
  auto cube = loadObj(test::sourceDir() / "examples" / "objects" / "grid_cube.obj");
  ASSERT_TRUE(cube.hasValue()) << cube.status().message();
  EXPECT_EQ(cube->primitives.size(), 12u);
  ASSERT_EQ(cube->textures.size(), 1u);  // one file, named by three materials
  EXPECT_EQ(cube->textures[0].type(), CV_32FC3);
  EXPECT_EQ(cube->primitives[0].albedo, cv::Vec3d(0.9, 0.25, 0.2));
  EXPECT_EQ(cube->primitives[0].texture, 0);
  EXPECT_EQ(cube->primitives[0].uvS, cv::Vec2d(1, 0));  // f 1/1 4/2 3/3: vt 2 - vt 1

  test::TempDir dir;
  const fs::path obj = dir / "o.obj";
  std::ofstream(obj) << "mtllib ../escape.mtl\n" << kQuad << "f 1 2 3\n";
  auto o = loadObj(obj);
  ASSERT_FALSE(o.hasValue());
  EXPECT_NE(o.status().message().find("o.obj line 1: mtllib"), std::string::npos) << o.status().message();
  std::ofstream(dir / "t.mtl") << "newmtl t\nmap_Kd /dev/zero\n";
  std::ofstream(obj) << "mtllib t.mtl\n" << kQuad << "f 1 2 3\n";
  o = loadObj(obj);
  ASSERT_FALSE(o.hasValue());
  EXPECT_NE(o.status().message().find("t.mtl line 2: map_Kd"), std::string::npos) << o.status().message();
}

TEST(RenderColour, TextureLookupIsBilinearRepeatingWithVUp) {
  Texture t(2, 2, CV_32FC3);
  t.at<cv::Vec3f>(0, 0) = {1, 0, 0};  // top left: v = 1
  t.at<cv::Vec3f>(0, 1) = {0, 1, 0};
  t.at<cv::Vec3f>(1, 0) = {0, 0, 1};  // bottom left: v = 0
  t.at<cv::Vec3f>(1, 1) = {1, 1, 1};
  EXPECT_DOUBLE_EQ(sampleTexture(t, 0.25, 0.75, 0), 1.0);  // the top-left texel's centre
  EXPECT_DOUBLE_EQ(sampleTexture(t, 0.25, 0.25, 2), 1.0);  // bottom left
  EXPECT_DOUBLE_EQ(sampleTexture(t, 1.25, -0.75, 2), 1.0);  // repeated
  EXPECT_NEAR(sampleTexture(t, 0.5, 0.75, 0), 0.5, 1e-12);  // between the top two
  EXPECT_NEAR(sampleTexture(t, 0.75, 0.25, kGrey), 1.0, 1e-6);
}

TEST(RenderColour, TheDrawnChannelsAlbedoScalesTheShadeAndAWhiteObjectIsUnchanged) {
  const cv::Matx33d R = cv::Matx33d::eye();
  VirtualObject white = makeCube(0, 0), red = makeCube(0, 0);
  for (Primitive& p : red.primitives) p.albedo = {0.8, 0.4, 0.1};
  VirtualObject grey = white;
  prepareForView(white, R, {0, 0, 0.6}, 0.1, 2);
  prepareForView(grey, R, {0, 0, 0.6}, 0.1, kGrey);
  ASSERT_EQ(white.primitives.size(), grey.primitives.size());
  for (size_t i = 0; i < grey.primitives.size(); ++i) EXPECT_EQ(white.primitives[i].shade, grey.primitives[i].shade);
  for (int c = 0; c < 3; ++c) {
    VirtualObject v = red;
    prepareForView(v, R, {0, 0, 0.6}, 0.1, c);
    for (size_t i = 0; i < v.primitives.size(); ++i)
      EXPECT_NEAR(v.primitives[i].shade, grey.primitives[i].shade * red.primitives[0].albedo[c], 1e-12);
  }
}

TEST(RenderColour, BayerSitesFollowThePatternsName) {
  for (BayerPattern p : {BayerPattern::kRG, BayerPattern::kGR, BayerPattern::kGB, BayerPattern::kBG}) {
    const std::string name(bayerPatternName(p));  // the top-left block, row by row: R G / G B for "RG"
    // The second row: the first reversed, R and B swapped (RG over GB, GR over BG).
    std::string second(name.rbegin(), name.rend());
    for (char& ch : second) ch = ch == 'R' ? 'B' : ch == 'B' ? 'R' : ch;
    const std::string block = name + second;
    for (int c = 0; c < 3; ++c) {
      const SiteMask m = bayerSites(p, c);
      for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x)
          EXPECT_EQ(onSite(m, x, y), block[static_cast<size_t>((y % 2) * 2 + x % 2)] == "RGB"[c]) << name << c;
    }
  }
  const SiteMask all = bayerSites(BayerPattern::kNone, 0);
  EXPECT_TRUE(all[0] && all[1] && all[2] && all[3]);
}

TEST(RenderColour, BayerCompositeDrawsEachChannelAtItsOwnSites) {
  // A flat red square facing the camera, sharp, over a mosaic of 50 DN.
  VirtualObject sq;
  sq.name = "square";
  Primitive p;
  p.origin = {-1, -1, 0};
  p.edgeS = {2, 0, 0};
  p.edgeT = {0, 2, 0};
  p.albedo = {1.0, 0.5, 0.0};
  sq.primitives.push_back(p);
  BayerRequest req;
  req.camera = RenderCamera{64, 48, 400, 400, 31.5, 23.5, {}};
  req.pose = {{0, 0, 0}, {0, 0, 1.0}, 0.05};  // 2 units of 0.05 m at 1 m: 40 px
  req.pattern = BayerPattern::kRG;
  for (auto& ch : req.channels) {
    ch.levels.levels = {10, 210};
  }
  CompositeOptions opt;
  opt.blur = false;
  const cv::Mat mosaic(48, 64, CV_8UC1, cv::Scalar(50));
  auto out = compositeBayerFrame(mosaic, 255, sq, req, opt, nullptr);
  ASSERT_TRUE(out.hasValue()) << out.status().message();
  // The shade of a face towards the camera (the fixed light), as prepareForView gives it.
  VirtualObject lit = sq;
  lit.primitives[0].albedo = {1, 1, 1};
  prepareForView(lit, cv::Matx33d::eye(), {0, 0, 1.0}, 0.05, kGrey);
  const double shade = lit.primitives[0].shade;
  const double expect[3] = {10 + 200 * shade, 10 + 200 * shade * 0.5, 10};
  for (int y = 20; y < 28; ++y)
    for (int x = 28; x < 36; ++x) {
      const int c = (y % 2 == 0) ? (x % 2 == 0 ? 0 : 1) : (x % 2 == 0 ? 1 : 2);
      EXPECT_NEAR(out->image.at<uint8_t>(y, x), expect[c], 0.51) << x << "," << y;
    }
  EXPECT_EQ(out->image.at<uint8_t>(2, 2), 50);  // outside the object: untouched
  // Lateral magnification about the principal point: R's image is larger.
  BayerRequest wide = req;
  wide.channels[0].lateral = 0.1;
  auto w = compositeBayerFrame(mosaic, 255, sq, wide, opt, nullptr);
  ASSERT_TRUE(w.hasValue());
  // The square spans x 11.5 .. 51.5 in green; R's 1.1 times that about cx: 9.5 .. 53.5.
  EXPECT_EQ(out->image.at<uint8_t>(24, 10), 50);
  EXPECT_NEAR(w->image.at<uint8_t>(24, 10), expect[0], 0.51);
  EXPECT_EQ(w->image.at<uint8_t>(25, 10), 50);  // a G site there: green is not magnified
  // A mosaic of another size, and no pattern, are refused.
  req.pattern = BayerPattern::kNone;
  EXPECT_FALSE(compositeBayerFrame(mosaic, 255, sq, req, opt, nullptr).hasValue());
}

TEST(RenderColour, PlateauLevelsOnOneChannelsSites) {
  // A synthetic mosaic: every R site 100, G 150, B 200, plus a marker-sized
  // square; the sites' levels come back per channel, with no noise.
  cv::Mat m(200, 200, CV_8UC1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) m.at<uint8_t>(y, x) = (y % 2 == 0) ? (x % 2 == 0 ? 100 : 150) : (x % 2 == 0 ? 150 : 200);
  const std::array<cv::Point2d, 4> corners{{{60, 60}, {140, 60}, {140, 140}, {60, 140}}};
  for (int c = 0; c < 3; ++c) {
    auto l = measureMarkerLevels(m, corners, 1.0, bayerSites(BayerPattern::kRG, c));
    ASSERT_TRUE(l.hasValue()) << l.status().message();
    EXPECT_DOUBLE_EQ(l->levels.paperLevel, 100.0 + 50.0 * c);
    EXPECT_DOUBLE_EQ(l->paperSigma, 0.0);
  }
}

}  // namespace
}  // namespace blurmatch::render

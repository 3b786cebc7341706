// `blurmatch simulate` in colour end to end: the shipped colour scene
// (config/scenes/colour.yaml, 1024x768 BayerRG8) writes a session that `info`
// reads as a Bayer RG colour session, its frames the raw mosaic (one channel),
// its truth the focus side of each frame; the warm light and the white balance
// that undoes it leave R, G and B sites of the paper at one level. An RGB8 scene
// writes three-channel frames.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/files.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

namespace fs = std::filesystem;
using test::runBlurmatch;

TEST(SimulateColour, ShippedSceneIsABayerSessionThatInfoReadsAsColour) {
  test::TempDir dir;
  const auto out = dir / "colour";
  const auto scene = test::sourceDir() / "config" / "scenes" / "colour.yaml";
  auto r = runBlurmatch({"simulate", "--scene", scene.string(), "--out", out.string(), "--jobs", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.err;

  auto info = runBlurmatch({"info", out.string(), "--json"});
  ASSERT_EQ(info.exitCode, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["camera"]["pixel_format"], "BayerRG8");
  EXPECT_EQ(j["camera"]["colour"], true);
  EXPECT_EQ(j["camera"]["bayer_pattern"], "RG");
  EXPECT_EQ(j["camera"]["width"], 1024);
  EXPECT_EQ(j["frames"]["total"], 6);

  // Truth: the focus side of every frame, as the scene gives it.
  const int signs[] = {1, 1, -1, 1, -1, 1};
  std::ifstream truth(out / "truth.jsonl");
  std::string line;
  int n = 0;
  while (std::getline(truth, line)) {
    const auto t = nlohmann::json::parse(line);
    ASSERT_TRUE(t.contains("defocus_sign")) << line;
    EXPECT_EQ(t["defocus_sign"], signs[n]) << line;
    EXPECT_TRUE(t["effects"].contains("chromatic_aberration"));
    EXPECT_TRUE(t["effects"].contains("white_balance"));
    ++n;
  }
  EXPECT_EQ(n, 6);

  // The raw mosaic: one channel. Frame 0 has the marker at the centre, in
  // focus; the paper ring right of its body (110 to 125 px from the centre):
  // R (even x, even y), G and B sites at one level, the light (1.15, 1, 0.7)
  // times the white balance (0.87, 1.43) being neutral, 6000 e- / 1.15 of a
  // 10000 e- full well at 255 DN: about 133 DN.
  auto png = readPngGray(out / "frames" / "000000.png");
  ASSERT_TRUE(png.hasValue()) << png.status().toString();
  const cv::Mat m = *png;
  ASSERT_EQ(m.type(), CV_8UC1);
  ASSERT_EQ(m.cols, 1024);
  double sum[3] = {0, 0, 0};
  int count[3] = {0, 0, 0};
  for (int y = 364; y < 404; ++y)
    for (int x = 622; x < 636; ++x) {
      const int c = (x % 2 == 0 && y % 2 == 0) ? 0 : (x % 2 == 1 && y % 2 == 1) ? 2 : 1;
      sum[c] += m.at<uint8_t>(y, x);
      ++count[c];
    }
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(sum[c] / count[c], 133.0, 3.0) << "channel " << c;
}

TEST(SimulateColour, Rgb8SceneWritesThreeChannelFrames) {
  test::TempDir dir;
  // A red paper under white light: R bright, G and B dark on the paper.
  test::writeText(dir / "rgb.yaml",
                  "camera: {width: 320, height: 240, fx: 400, pixel_format: RGB8}\n"
                  "marker: {size_m: 0.1, paper_albedo: [0.85, 0.1, 0.1], background_albedo: [0.3, 0.3, 0.3]}\n"
                  "noise: {enabled: false}\n"
                  "frames:\n  - {r_px: 1, rvec: [3.1416, 0, 0], tvec: [0, 0, 0.6]}\n");
  const auto out = dir / "rgb";
  auto r = runBlurmatch({"simulate", "--scene", (dir / "rgb.yaml").string(), "--out", out.string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto info = runBlurmatch({"info", out.string(), "--json"});
  ASSERT_EQ(info.exitCode, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["camera"]["pixel_format"], "RGB8");
  auto png = readPngBgr(out / "frames" / "000000.png");
  ASSERT_TRUE(png.hasValue()) << png.status().toString();
  const cv::Mat m = *png;
  ASSERT_EQ(m.type(), CV_8UC3);
  // The paper ring right of the body (the body is 67 px wide at 0.6 m: the ring from about 36 px).
  const cv::Vec3b paper = m.at<cv::Vec3b>(120, 160 + 44);  // B, G, R
  EXPECT_NEAR(paper[2], 153, 3);  // 6000 e- of a 10000 e- full well at 255 DN
  EXPECT_NEAR(paper[1], 18, 2);  // 0.1 / 0.85 of that
  EXPECT_NEAR(paper[0], 18, 2);
  // The estimating verbs refuse a colour session (docs/session-format.md).
  auto est = runBlurmatch({"estimate", out.string()});
  EXPECT_EQ(est.exitCode, 2) << est.out << est.err;
  EXPECT_NE(est.err.find("colour sessions"), std::string::npos) << est.err;
}

}  // namespace
}  // namespace blurmatch

// Colour camera formats: the PFNC names the configuration takes, colour
// sessions written and read back losslessly (a Bayer mosaic raw, RGB8 in three
// channels), refused by the estimating readers, and demosaiced for display only.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <tuple>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "config/config.h"
#include "config/files.h"
#include "render/live_window.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch {
namespace {

using ::testing::HasSubstr;

TEST(ColourFormats, EveryBayerNameAndRgb8LoadWithDepthAndPattern) {
  struct Case {
    const char* name;
    int bits;
    BayerPattern pattern;
  };
  const Case cases[] = {{"BayerRG8", 8, BayerPattern::kRG},   {"BayerGR10", 10, BayerPattern::kGR},
                        {"BayerGB12", 12, BayerPattern::kGB}, {"BayerBG16", 16, BayerPattern::kBG},
                        {"BayerBG8", 8, BayerPattern::kBG},   {"RGB8", 8, BayerPattern::kNone},
                        {"Mono12", 12, BayerPattern::kNone}};
  for (const auto& c : cases) {
    auto cam = loadCameraConfigFromString(std::string("pixel_format: ") + c.name + "\n", "camera.yaml");
    ASSERT_TRUE(cam.hasValue()) << c.name << ": " << cam.status().message();
    EXPECT_EQ(pixelFormatName(cam->pixelFormat), c.name);
    EXPECT_EQ(pixelFormatBitDepth(cam->pixelFormat), c.bits) << c.name;
    EXPECT_EQ(pixelFormatBayerPattern(cam->pixelFormat), c.pattern) << c.name;
    EXPECT_EQ(pixelFormatIsColour(cam->pixelFormat), std::string(c.name).rfind("Mono", 0) != 0) << c.name;
    EXPECT_EQ(pixelFormatChannels(cam->pixelFormat), std::string(c.name) == "RGB8" ? 3 : 1) << c.name;
    // Written and loaded again: the same format.
    auto again = loadCameraConfigFromString(toYaml(*cam), "again.yaml");
    ASSERT_TRUE(again.hasValue()) << again.status().message();
    EXPECT_EQ(again->pixelFormat, cam->pixelFormat);
  }
  // All 21 names are known, each once.
  int known = 0;
  for (const char* p : {"RG", "GR", "GB", "BG"})
    for (const char* b : {"8", "10", "12", "16"}) known += pixelFormatFromName(std::string("Bayer") + p + b).has_value();
  EXPECT_EQ(known, 16);
  EXPECT_FALSE(pixelFormatFromName("BayerRG12p"));
  EXPECT_FALSE(pixelFormatFromName("YUV422_8"));
}

TEST(ColourFormats, AnotherNameIsRefusedListingTheAcceptedOnes) {
  auto cam = loadCameraConfigFromString("width: 640\npixel_format: BayerRG14\n", "camera.yaml");
  ASSERT_FALSE(cam.hasValue());
  const std::string m = cam.status().message();
  EXPECT_THAT(m, HasSubstr("camera.yaml line 2: pixel_format: \"BayerRG14\" is not one of Mono8, Mono10, Mono12, "
                           "Mono16, BayerRG8, BayerGR8, BayerGB8, BayerBG8, BayerRG10"));
  EXPECT_THAT(m, HasSubstr("BayerBG16, RGB8"));
}

session::SessionInfo colourInfo(const std::string& format, int bitDepth) {
  session::SessionInfo info;
  info.source = "test";
  info.camera.width = 6;
  info.camera.height = 4;
  info.camera.pixelFormat = format;
  info.camera.bitDepth = bitDepth;
  info.camera.extra["white_balance"] = {1.9, 1.4};
  return info;
}

TEST(ColourSessions, BayerAndRgb8FramesReadBackExactlyAndOnlyWhereColourIsAsked) {
  test::TempDir dir;
  cv::RNG rng(36);
  struct Case {
    const char* format;
    int bits;
    int type;
  };
  for (const Case c : {Case{"BayerGB8", 8, CV_8UC1}, Case{"BayerRG12", 12, CV_16UC1}, Case{"RGB8", 8, CV_8UC3}}) {
    const auto folder = dir / c.format;
    cv::Mat frame(4, 6, c.type);
    rng.fill(frame, cv::RNG::UNIFORM, 0, (1 << c.bits));
    {
      auto w = session::SessionWriter::create(folder, colourInfo(c.format, c.bits));
      ASSERT_TRUE(w.hasValue()) << w.status().message();
      session::FrameRecord r;
      r.index = 0;
      ASSERT_TRUE((*w)->writeFrame(r, &frame)) << c.format;
      // A mosaic is one channel; RGB8 three: the other kind is refused.
      cv::Mat wrong(4, 6, c.type == CV_8UC3 ? CV_8UC1 : CV_8UC3, cv::Scalar::all(1));
      r.index = 1;
      Status refused = (*w)->writeFrame(r, &wrong);
      EXPECT_FALSE(refused) << c.format;
      ASSERT_TRUE((*w)->close());
    }
    // The default reader (the estimating verbs') refuses it, saying why.
    auto refused = session::SessionReader::open(folder);
    ASSERT_FALSE(refused.hasValue());
    EXPECT_EQ(refused.status().code(), StatusCode::kUnsupported);
    EXPECT_THAT(refused.status().message(), HasSubstr(session::kColourRefusal));
    EXPECT_THAT(refused.status().message(), HasSubstr(std::string("\"") + c.format + "\""));

    session::ReadOptions options;
    options.colour = true;
    options.checkImages = true;
    auto reader = session::SessionReader::open(folder, options);
    ASSERT_TRUE(reader.hasValue()) << reader.status().message();
    EXPECT_EQ(reader->info().camera.extra["white_balance"], nlohmann::json::array({1.9, 1.4}));
    auto back = reader->loadImage(reader->frames().at(0));
    ASSERT_TRUE(back.hasValue()) << back.status().message();
    ASSERT_EQ(back->type(), c.type) << c.format;
    EXPECT_EQ(cv::norm(*back, frame, cv::NORM_INF), 0.0) << c.format;
  }
}

// What another PNG reader sees (OpenCV's, which shares no code with ours): the
// RGB8 frame's colours in their places, the 12-bit mosaic's samples unscaled.
TEST(ColourSessions, AnotherPngReaderSeesTheSameSamples) {
  test::TempDir dir;
  cv::Mat rgb(4, 6, CV_8UC3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(10 * x), uint8_t(40 + y), uint8_t(200 - x));
  cv::Mat mosaic(4, 6, CV_16UC1);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) mosaic.at<uint16_t>(y, x) = uint16_t(1000 * y + 7 * x + 3);
  for (const auto& [format, bits, image] : {std::tuple<const char*, int, cv::Mat>{"RGB8", 8, rgb},
                                            std::tuple<const char*, int, cv::Mat>{"BayerBG12", 12, mosaic}}) {
    auto w = session::SessionWriter::create(dir / format, colourInfo(format, bits));
    ASSERT_TRUE(w.hasValue()) << w.status().message();
    session::FrameRecord r;
    r.index = 0;
    ASSERT_TRUE((*w)->writeFrame(r, &image));
    ASSERT_TRUE((*w)->close());
    const cv::Mat decoded = cv::imread((dir / format / "frames/000000.png").string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(decoded.type(), image.type()) << format;
    EXPECT_EQ(cv::norm(decoded, image, cv::NORM_INF), 0.0) << format;
  }
}

TEST(ColourSessions, BitDepthBeyondTheFormatAndUnknownColourNamesAreRefused) {
  auto info = colourInfo("BayerRG8", 12);
  auto bad = session::sessionInfoFromJson(session::toJson(info), "session.json");
  ASSERT_FALSE(bad.hasValue());
  EXPECT_THAT(bad.status().message(), HasSubstr("camera.bit_depth 12 is more than BayerRG8 holds (8 bits)"));
  auto wb = colourInfo("BayerRG8", 8);
  wb.camera.extra["white_balance"] = {1.9, -1.0};
  auto badWb = session::sessionInfoFromJson(session::toJson(wb), "session.json");
  ASSERT_FALSE(badWb.hasValue());
  EXPECT_THAT(badWb.status().message(),
              HasSubstr("session.json: camera.white_balance: expected [R, B], two positive numbers (the gains "
                        "relative to G), got [1.9,-1.0]"));
  auto yuv = session::sessionInfoFromJson(session::toJson(colourInfo("YUV422_8", 8)), "session.json");
  ASSERT_FALSE(yuv.hasValue());
  EXPECT_EQ(yuv.status().code(), StatusCode::kUnsupported);
  EXPECT_THAT(yuv.status().message(), HasSubstr("is a colour format this build does not read"));
}

// A scene of one colour seen through each pattern: the mosaic holds that
// colour's R, G or B at each site, and the picture shown is that colour.
TEST(ColourDisplay, EachPatternDemosaicsToTheSceneColour) {
  // PFNC: the pattern names the top-left 2 x 2 block row by row.
  struct Case {
    const char* format;
    char site[4];  // (0,0), (1,0), (0,1), (1,1) as (x, y)
  };
  const Case cases[] = {{"BayerRG8", {'R', 'G', 'G', 'B'}},
                        {"BayerGR8", {'G', 'R', 'B', 'G'}},
                        {"BayerGB8", {'G', 'B', 'R', 'G'}},
                        {"BayerBG8", {'B', 'G', 'G', 'R'}}};
  const int red = 200, green = 120, blue = 40;
  for (const auto& c : cases) {
    cv::Mat mosaic(16, 16, CV_8UC1);
    for (int y = 0; y < mosaic.rows; ++y)
      for (int x = 0; x < mosaic.cols; ++x) {
        const char s = c.site[(y % 2) * 2 + (x % 2)];
        mosaic.at<uint8_t>(y, x) = static_cast<uint8_t>(s == 'R' ? red : s == 'G' ? green : blue);
      }
    auto bgr = render::displayBgr(mosaic, c.format, 255.0);
    ASSERT_TRUE(bgr.hasValue()) << bgr.status().message();
    ASSERT_EQ(bgr->type(), CV_8UC3);
    const cv::Vec3b centre = bgr->at<cv::Vec3b>(8, 8);
    EXPECT_NEAR(centre[2], red, 2) << c.format;
    EXPECT_NEAR(centre[1], green, 2) << c.format;
    EXPECT_NEAR(centre[0], blue, 2) << c.format;
  }
  // A 12-bit mosaic scaled by its full scale; RGB8 shown as it is; the wrong kind refused.
  cv::Mat twelve(8, 8, CV_16UC1, cv::Scalar(4095));
  auto white = render::displayBgr(twelve, "BayerRG12", 4095.0);
  ASSERT_TRUE(white.hasValue());
  EXPECT_EQ(white->at<cv::Vec3b>(4, 4), cv::Vec3b(255, 255, 255));
  cv::Mat rgb(4, 4, CV_8UC3, cv::Scalar(10, 20, 30));
  auto shown = render::displayBgr(rgb, "RGB8", 255.0);
  ASSERT_TRUE(shown.hasValue());
  EXPECT_EQ(cv::norm(*shown, rgb, cv::NORM_INF), 0.0);
  EXPECT_FALSE(render::displayBgr(rgb, "BayerRG8", 255.0).hasValue());
  EXPECT_FALSE(render::displayBgr(twelve, "RGB8", 255.0).hasValue());
}

}  // namespace
}  // namespace blurmatch

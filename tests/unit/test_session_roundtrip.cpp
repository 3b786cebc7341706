// Round trips through SessionWriter and SessionReader, and the JSON conversion.
#include <cstdint>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch::session {
namespace {

using nlohmann::json;
using test::TempDir;

SessionInfo calibratedInfo(int width = 64, int height = 48, int bitDepth = 8) {
  SessionInfo info;
  info.source = "hw_sim:unit";
  info.camera.width = width;
  info.camera.height = height;
  info.camera.bitDepth = bitDepth;
  info.camera.pixelFormat = bitDepth <= 8 ? "Mono8" : "Mono12";
  Intrinsics in;
  in.fx = 1100.0;
  in.fy = 1101.5;
  in.cx = (width - 1) / 2.0;
  in.cy = (height - 1) / 2.0;
  in.distortion = {0.01, -0.02, 0.001, 0.0, 0.003};
  info.camera.intrinsics = in;
  MarkerInfo marker;
  marker.sizeM = 0.1;
  marker.id = 7;
  info.marker = marker;
  return info;
}

cv::Mat randomImage(int width, int height, int type, int maxValue, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> value(0, maxValue);
  cv::Mat m(height, width, type);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      if (type == CV_8UC1)
        m.at<uint8_t>(y, x) = static_cast<uint8_t>(value(rng));
      else
        m.at<uint16_t>(y, x) = static_cast<uint16_t>(value(rng));
    }
  return m;
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && cv::countNonZero(a != b) == 0;
}

TEST(SessionRoundTrip, InfoWithIntrinsicsAndMarker) {
  TempDir tmp;
  SessionInfo info = calibratedInfo();
  {
    auto writer = SessionWriter::create(tmp / "s", info);
    ASSERT_TRUE(writer) << writer.status().toString();
    ASSERT_TRUE((*writer)->close());
  }
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  const SessionInfo& got = reader->info();
  EXPECT_EQ(got.format, kFormat);
  EXPECT_EQ(got.source, "hw_sim:unit");
  EXPECT_EQ(got.camera.width, 64);
  EXPECT_EQ(got.camera.height, 48);
  EXPECT_EQ(got.camera.bitDepth, 8);
  EXPECT_EQ(got.camera.pixelFormat, "Mono8");
  ASSERT_TRUE(got.camera.intrinsics.has_value());
  EXPECT_EQ(got.camera.intrinsics->fx, 1100.0);
  EXPECT_EQ(got.camera.intrinsics->fy, 1101.5);
  EXPECT_EQ(got.camera.intrinsics->cx, 31.5);
  EXPECT_EQ(got.camera.intrinsics->cy, 23.5);
  EXPECT_EQ(got.camera.intrinsics->distortion, info.camera.intrinsics->distortion);
  ASSERT_TRUE(got.marker.has_value());
  EXPECT_EQ(got.marker->sizeM, 0.1);
  EXPECT_EQ(got.marker->id, 7);
  EXPECT_TRUE(reader->frames().empty());
  EXPECT_FALSE(reader->hasTruth());
  EXPECT_TRUE(reader->warnings().empty());
}

TEST(SessionRoundTrip, InfoWithoutIntrinsicsOrMarker) {
  TempDir tmp;
  SessionInfo info = calibratedInfo();
  info.camera.intrinsics.reset();
  info.marker.reset();
  json j = toJson(info);
  EXPECT_FALSE(j["camera"].contains("fx"));
  EXPECT_FALSE(j["camera"].contains("distortion"));
  EXPECT_FALSE(j.contains("marker"));
  auto writer = SessionWriter::create(tmp / "s", info);
  ASSERT_TRUE(writer) << writer.status().toString();
  ASSERT_TRUE((*writer)->close());
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_FALSE(reader->info().camera.intrinsics.has_value());
  EXPECT_FALSE(reader->info().marker.has_value());
}

TEST(SessionJson, ZeroOrAbsentDistortionBothMeanNone) {
  json j = toJson(calibratedInfo());
  j["camera"]["distortion"] = {0, 0, 0, 0, 0};
  auto zero = sessionInfoFromJson(j, "session.json");
  ASSERT_TRUE(zero) << zero.status().toString();
  EXPECT_EQ(zero->camera.intrinsics->distortion, (std::array<double, 5>{}));
  j["camera"].erase("distortion");
  auto absent = sessionInfoFromJson(j, "session.json");
  ASSERT_TRUE(absent) << absent.status().toString();
  ASSERT_TRUE(absent->camera.intrinsics.has_value());
  EXPECT_EQ(absent->camera.intrinsics->distortion, (std::array<double, 5>{}));
}

TEST(SessionJson, MarkerWithoutIdOrSize) {
  json j = toJson(calibratedInfo());
  j["marker"] = json::object();
  auto info = sessionInfoFromJson(j, "session.json");
  ASSERT_TRUE(info) << info.status().toString();
  ASSERT_TRUE(info->marker.has_value());
  EXPECT_FALSE(info->marker->id.has_value());
  EXPECT_FALSE(info->marker->sizeM.has_value());
}

TEST(SessionRoundTrip, UnknownFieldsArePreservedEverywhere) {
  TempDir tmp;
  SessionInfo info = calibratedInfo();
  info.extra["stream_stats"] = {{"frames_lost", 3}, {"resends", 12}};
  info.camera.extra["serial"] = "A1234";
  info.marker->extra["printed_by"] = "lab printer";
  FrameRecord frame;
  frame.index = 0;
  frame.status = "missing";
  frame.extra["chunk"] = {{"frame_id", 65001}};
  TruthRecord truth;
  truth.index = 0;
  truth.extra["dt_ns"] = 33000000;
  {
    auto writer = SessionWriter::create(tmp / "s", info);
    ASSERT_TRUE(writer) << writer.status().toString();
    ASSERT_TRUE((*writer)->writeFrame(frame, nullptr));
    ASSERT_TRUE((*writer)->writeTruth(truth));
  }
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->info().extra, info.extra);
  EXPECT_EQ(reader->info().camera.extra, info.camera.extra);
  EXPECT_EQ(reader->info().marker->extra, info.marker->extra);
  ASSERT_EQ(reader->frames().size(), 1u);
  EXPECT_EQ(reader->frames()[0].extra, frame.extra);
  ASSERT_EQ(reader->truth().size(), 1u);
  EXPECT_EQ(reader->truth()[0].extra, truth.extra);

  // Written back unchanged: what was read, written again, reads the same.
  EXPECT_EQ(toJson(reader->info()), toJson(info));
  EXPECT_EQ(toJson(reader->frames()[0]), toJson(frame));
}

TEST(SessionJson, UnknownKeysFromAnOutsideToolSurviveParseAndWrite) {
  json line = json::parse(R"({"index": 3, "status": "incomplete", "vendor": {"x": [1, 2]}, "note": null})");
  auto frame = frameFromJson(line, "frames.jsonl line 1");
  ASSERT_TRUE(frame) << frame.status().toString();
  EXPECT_EQ(frame->extra["vendor"], json::parse(R"({"x": [1, 2]})"));
  json back = toJson(*frame);
  EXPECT_EQ(back["vendor"], line["vendor"]);
  EXPECT_EQ(back["index"], 3);
}

TEST(SessionRoundTrip, FramesWithAllOptionalFieldsAbsent) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", calibratedInfo());
  ASSERT_TRUE(writer) << writer.status().toString();
  FrameRecord missing;
  missing.index = 4;
  missing.status = "missing";
  ASSERT_TRUE((*writer)->writeFrame(missing, nullptr));
  json j = toJson(missing);
  EXPECT_EQ(j, json::parse(R"({"index": 4, "status": "missing"})"));
  ASSERT_TRUE((*writer)->close());

  auto reader = SessionReader::open(tmp / "s", {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 1u);
  const FrameRecord& f = reader->frames()[0];
  EXPECT_EQ(f.index, 4);
  EXPECT_EQ(f.status, "missing");
  EXPECT_FALSE(f.file);
  EXPECT_FALSE(f.timestampNs);
  EXPECT_FALSE(f.exposureUs);
  EXPECT_FALSE(f.gainDb);
  EXPECT_FALSE(f.triggerIndex);
  auto image = reader->loadImage(f);
  ASSERT_FALSE(image);
  EXPECT_EQ(image.status().code(), StatusCode::kInvalidArgument);
}

TEST(SessionRoundTrip, EightBitFramesAndAllFields) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", calibratedInfo());
  ASSERT_TRUE(writer) << writer.status().toString();
  std::vector<cv::Mat> images;
  for (int i = 0; i < 3; ++i) {
    images.push_back(randomImage(64, 48, CV_8UC1, 255, 100 + i));
    FrameRecord f;
    f.index = i;
    f.timestampNs = 1700000000000000000LL + i * 33333333LL;
    f.exposureUs = 8000.0 + i;
    f.gainDb = 1.5;
    f.triggerIndex = i + 10;
    ASSERT_TRUE((*writer)->writeFrame(f, &images.back()));
  }
  EXPECT_EQ((*writer)->framesWritten(), 3);
  ASSERT_TRUE((*writer)->close());

  auto reader = SessionReader::open(tmp / "s", {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const FrameRecord& f = reader->frames()[static_cast<size_t>(i)];
    EXPECT_EQ(f.index, i);
    EXPECT_EQ(f.file, frameFileName(i));
    EXPECT_EQ(f.timestampNs, 1700000000000000000LL + i * 33333333LL);
    EXPECT_EQ(f.exposureUs, 8000.0 + i);
    EXPECT_EQ(f.gainDb, 1.5);
    EXPECT_EQ(f.triggerIndex, i + 10);
    EXPECT_EQ(f.status, "ok");
    auto image = reader->loadImage(f);
    ASSERT_TRUE(image) << image.status().toString();
    EXPECT_TRUE(sameImage(*image, images[static_cast<size_t>(i)]));
  }
}

TEST(SessionRoundTrip, SixteenBitFramesOfATwelveBitCamera) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", calibratedInfo(40, 30, 12));
  ASSERT_TRUE(writer) << writer.status().toString();
  cv::Mat image = randomImage(40, 30, CV_16UC1, 4095, 7);
  image.at<uint16_t>(0, 0) = 4095;
  FrameRecord f;
  f.index = 0;
  ASSERT_TRUE((*writer)->writeFrame(f, &image));
  cv::Mat eight(30, 40, CV_8UC1, cv::Scalar(3));
  f.index = 1;
  Status refused = (*writer)->writeFrame(f, &eight);
  EXPECT_FALSE(refused);
  EXPECT_NE(refused.message().find("bit_depth 12"), std::string::npos) << refused.message();
  ASSERT_TRUE((*writer)->close());

  auto reader = SessionReader::open(tmp / "s", {.checkImages = true});
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_EQ(reader->frames().size(), 1u);
  auto loaded = reader->loadImage(reader->frames()[0]);
  ASSERT_TRUE(loaded) << loaded.status().toString();
  EXPECT_EQ(loaded->type(), CV_16UC1);
  EXPECT_TRUE(sameImage(*loaded, image));
}

TEST(SessionRoundTrip, Truth) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", calibratedInfo());
  ASSERT_TRUE(writer) << writer.status().toString();
  cv::Mat image = randomImage(64, 48, CV_8UC1, 255, 1);
  for (int i = 0; i < 2; ++i) {
    FrameRecord f;
    f.index = i;
    ASSERT_TRUE((*writer)->writeFrame(f, &image));
    TruthRecord t;
    t.index = i;
    t.rPx = 2.0 + i;
    t.lPx = 1.5;
    t.thetaRad = 0.3927;
    t.rvec = {0.1, -0.2, 0.0};
    t.tvec = {0.01, 0.0, 0.9};
    if (i == 1) {
      t.effects = json::parse(R"({"response_curve": {"gamma": 2.2}})");
      t.exposureUs = 4000.0;
    }
    ASSERT_TRUE((*writer)->writeTruth(t));
  }
  ASSERT_TRUE((*writer)->close());
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  ASSERT_TRUE(reader->hasTruth());
  ASSERT_EQ(reader->truth().size(), 2u);
  const TruthRecord* t1 = reader->truthFor(1);
  ASSERT_NE(t1, nullptr);
  EXPECT_EQ(t1->rPx, 3.0);
  EXPECT_EQ(t1->lPx, 1.5);
  EXPECT_EQ(t1->thetaRad, 0.3927);
  EXPECT_EQ(t1->rvec, (std::array<double, 3>{0.1, -0.2, 0.0}));
  EXPECT_EQ(t1->tvec, (std::array<double, 3>{0.01, 0.0, 0.9}));
  EXPECT_EQ(t1->effects["response_curve"]["gamma"], 2.2);
  EXPECT_EQ(t1->exposureUs, 4000.0);
  const TruthRecord* t0 = reader->truthFor(0);
  ASSERT_NE(t0, nullptr);
  EXPECT_EQ(t0->effects, json::object());
  EXPECT_FALSE(t0->exposureUs);
  EXPECT_EQ(reader->truthFor(2), nullptr);
}

TEST(SessionRoundTrip, UpdateInfoRewritesSessionJson) {
  TempDir tmp;
  auto writer = SessionWriter::create(tmp / "s", calibratedInfo());
  ASSERT_TRUE(writer) << writer.status().toString();
  SessionInfo info = calibratedInfo();
  info.extra["stream_stats"] = {{"frames", 10}};
  ASSERT_TRUE((*writer)->updateInfo(info));
  ASSERT_TRUE((*writer)->close());
  auto reader = SessionReader::open(tmp / "s");
  ASSERT_TRUE(reader) << reader.status().toString();
  EXPECT_EQ(reader->info().extra["stream_stats"]["frames"], 10);
}

TEST(SessionJson, SpecExampleParses) {
  json j = json::parse(R"({
    "format": "blurmatch.session/1",
    "source": "aravis:Aravis-Fake-GV01",
    "camera": {"width": 1024, "height": 768, "pixel_format": "Mono8", "bit_depth": 8,
               "fx": 1100.0, "fy": 1100.0, "cx": 511.5, "cy": 383.5,
               "distortion": [0.0, 0.0, 0.0, 0.0, 0.0]},
    "marker": {"size_m": 0.100, "id": 7}})");
  auto info = sessionInfoFromJson(j, "session.json");
  ASSERT_TRUE(info) << info.status().toString();
  EXPECT_EQ(info->camera.intrinsics->cx, 511.5);
  EXPECT_EQ(toJson(*info), j);

  json frame = json::parse(R"({"index": 0, "file": "frames/000000.png", "timestamp_ns": 1700000000000000000,
      "exposure_us": 8000.0, "gain_db": 0.0, "trigger_index": 0, "status": "ok"})");
  auto f = frameFromJson(frame, "frames.jsonl line 1");
  ASSERT_TRUE(f) << f.status().toString();
  EXPECT_EQ(f->timestampNs, 1700000000000000000LL);
  EXPECT_EQ(toJson(*f), frame);

  json truth = json::parse(R"({"index": 0, "r_px": 2.0, "l_px": 1.5, "theta_rad": 0.3927,
      "rvec": [0.1, -0.2, 0.0], "tvec": [0.01, 0.0, 0.9], "effects": {"response_curve": {"gamma": 2.2}}})");
  auto t = truthFromJson(truth, "truth.jsonl line 1");
  ASSERT_TRUE(t) << t.status().toString();
  EXPECT_EQ(toJson(*t), truth);
}

TEST(SessionJson, FrameFileName) {
  EXPECT_EQ(frameFileName(0), "frames/000000.png");
  EXPECT_EQ(frameFileName(123), "frames/000123.png");
  EXPECT_EQ(frameFileName(1234567), "frames/1234567.png");
}

}  // namespace
}  // namespace blurmatch::session

// Colour cameras through `blurmatch capture`: the stock Aravis fake camera in
// each Bayer pattern and RGB8, every stored frame compared byte for byte with
// the buffer Aravis delivers for the same frame (read here straight through
// libaravis, none of blurmatch's camera code), and our simulated camera's
// Bayer and RGB8 (from its grey render), with chunks and packet resend.
#include <arv.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "config/files.h"
#include "hw_sim/camera/frame_source.h"
#include "session/session.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace {

// Loopback addresses of these tests alone (scripts/test.sh adds them to lo).
constexpr const char* kFakeAddress = "127.0.0.151";
constexpr const char* kSimAddress = "127.0.0.152";
constexpr int kWidth = 64, kHeight = 48;

// Frames a stock-camera capture compares: 3, or BLURMATCH_COLOUR_FRAMES (the
// 200 of docs/acquisition.md's measurement).
int stockFrames() {
  const char* v = std::getenv("BLURMATCH_COLOUR_FRAMES");
  return v && std::atoi(v) > 0 ? std::atoi(v) : 3;
}

struct Grab {
  uint64_t frameId = 0;
  std::vector<uint8_t> bytes;
};

// `count` buffers of the camera at `address` in `format`, straight from
// libaravis (the reference: what the camera delivered).
std::vector<Grab> grabWithAravis(const std::string& address, const std::string& format, int count) {
  std::vector<Grab> out;
  GError* error = nullptr;
  ArvCamera* camera = arv_camera_new(address.c_str(), &error);
  if (!camera) {
    ADD_FAILURE() << "arv_camera_new(" << address << "): " << (error ? error->message : "?");
    if (error) g_error_free(error);
    return out;
  }
  arv_camera_set_pixel_format_from_string(camera, format.c_str(), &error);
  if (!error) arv_camera_set_region(camera, 0, 0, kWidth, kHeight, &error);
  // What the capture's rig sets (the defaults: exposure 2000 us, 30 Hz): the
  // fake camera's pixels scale with the exposure.
  if (!error) arv_camera_set_exposure_time(camera, 2000, &error);
  if (!error) arv_camera_set_frame_rate(camera, 30, &error);
  if (!error) arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  if (error) {
    ADD_FAILURE() << format << ": " << error->message;
    g_error_free(error);
    g_object_unref(camera);
    return out;
  }
  // Loopback delivers nothing through the packet socket.
  arv_gv_device_set_stream_options(ARV_GV_DEVICE(arv_camera_get_device(camera)),
                                   ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
  ArvStream* stream = arv_camera_create_stream(camera, nullptr, nullptr, &error);
  if (!stream) {
    ADD_FAILURE() << "stream: " << (error ? error->message : "?");
    if (error) g_error_free(error);
    g_object_unref(camera);
    return out;
  }
  const guint payload = arv_camera_get_payload(camera, nullptr);
  for (int i = 0; i < 32; ++i) arv_stream_push_buffer(stream, arv_buffer_new(payload, nullptr));
  arv_camera_start_acquisition(camera, nullptr);
  for (int tries = 0; static_cast<int>(out.size()) < count && tries < 4 * count; ++tries) {
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream, 2000000);
    if (!buffer) continue;
    if (arv_buffer_get_status(buffer) == ARV_BUFFER_STATUS_SUCCESS) {
      size_t size = 0;
      const auto* data = static_cast<const uint8_t*>(arv_buffer_get_image_data(buffer, &size));
      out.push_back({arv_buffer_get_frame_id(buffer), std::vector<uint8_t>(data, data + size)});
    }
    arv_stream_push_buffer(stream, buffer);
  }
  arv_camera_stop_acquisition(camera, nullptr);
  g_object_unref(stream);
  g_object_unref(camera);
  return out;
}

// A stored frame's samples in the order the camera sends them: row by row,
// 16-bit little-endian, RGB8 as R, G, B.
std::vector<uint8_t> storedBytes(const cv::Mat& image) {
  cv::Mat m = image;
  if (m.channels() == 3) {
    m = image.clone();
    for (int y = 0; y < m.rows; ++y)
      for (auto* p = m.ptr<uint8_t>(y), *end = p + 3 * m.cols; p != end; p += 3) std::swap(p[0], p[2]);
  }
  std::vector<uint8_t> out;
  for (int y = 0; y < m.rows; ++y) {
    const auto* row = m.ptr<uint8_t>(y);
    out.insert(out.end(), row, row + m.cols * m.elemSize());
  }
  return out;
}

std::string rigFor(const std::string& deviceId, const std::string& format, const std::string& extra = "") {
  return "camera:\n  device_id: " + deviceId + "\n  pixel_format: " + format + "\n  width: " + std::to_string(kWidth) +
         "\n  height: " + std::to_string(kHeight) + "\n" + extra;
}

class ColourCapture : public ::testing::TestWithParam<const char*> {};

TEST_P(ColourCapture, StockFakeCameraFramesAreStoredAsAravisDeliversThem) {
  if (!test::programExists("arv-fake-gv-camera-0.8")) GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed";
  const std::string skip = test::prepareLoopbackAddress(kFakeAddress);
  if (!skip.empty()) GTEST_SKIP() << skip;
  const std::string format = GetParam();
  const int frames = stockFrames();
  // The fake camera's frames are a function of the frame's id (and format,
  // size, exposure, gain): a fresh camera counts its ids from the same start,
  // so the reference buffers and the captured frames are the same frames.
  std::vector<Grab> reference;
  {
    test::Child fake({"arv-fake-gv-camera-0.8", "-i", kFakeAddress, "-s", "GV151"});
    ASSERT_TRUE(fake.started());
    ASSERT_TRUE(test::waitForCamera(kFakeAddress, 5));
    reference = grabWithAravis(kFakeAddress, format, frames + 2);
  }
  ASSERT_GE(static_cast<int>(reference.size()), frames + 1);
  // Frames differ from one another: matching them by id is not trivial.
  EXPECT_NE(reference[0].bytes, reference[1].bytes);

  test::Child fake({"arv-fake-gv-camera-0.8", "-i", kFakeAddress, "-s", "GV151"});
  ASSERT_TRUE(fake.started());
  ASSERT_TRUE(test::waitForCamera(kFakeAddress, 5));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", rigFor("Aravis-Fake-GV151", format, "trigger: {backend: none}\n"));
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--frames", std::to_string(frames),
                               "--out", (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err << r.out;

  session::ReadOptions options;
  options.checkImages = true;
  options.colour = true;
  auto s = session::SessionReader::open(dir / "s", options);
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  EXPECT_EQ(s->info().camera.pixelFormat, format);
  EXPECT_EQ(s->info().camera.bitDepth, 8);
  // The stock camera has no BalanceRatio: no white balance is claimed.
  EXPECT_FALSE(s->info().camera.extra.contains("white_balance")) << s->info().camera.extra.dump();
  EXPECT_TRUE(s->info().extra["acquisition"]["read_back"]["white_balance"].is_null());

  std::map<uint64_t, const Grab*> byId;
  for (const auto& g : reference) byId[g.frameId] = &g;
  int compared = 0;
  for (const auto& f : s->frames()) {
    ASSERT_EQ(f.status, "ok");
    auto image = s->loadImage(f);
    ASSERT_TRUE(image.hasValue()) << image.status().message();
    EXPECT_EQ(image->channels(), format == "RGB8" ? 3 : 1);
    const auto it = byId.find(f.extra["frame_id"].get<uint64_t>());
    if (it == byId.end()) continue;
    EXPECT_EQ(storedBytes(*image), it->second->bytes) << format << " frame " << f.index;
    ++compared;
  }
  EXPECT_EQ(compared, frames) << "frames of the capture with an Aravis buffer of the same id";
  std::printf("%s: %d frames stored as Aravis delivered them, byte for byte\n", format.c_str(), compared);

  // estimate reads a Bayer session (the fake camera's frames hold no marker:
  // each frame gets its status) and refuses RGB8; diagnose refuses both; info reads it.
  auto est = test::runBlurmatch({"estimate", (dir / "s").string(), "--json", "-"});
  if (format == "RGB8") {
    EXPECT_NE(est.exitCode, 0);
    EXPECT_NE(est.err.find("colour sessions"), std::string::npos) << est.err;
  } else {
    EXPECT_EQ(est.exitCode, 0) << est.err;
  }
  auto diag = test::runBlurmatch({"diagnose", (dir / "s").string()});
  EXPECT_NE(diag.exitCode, 0);
  EXPECT_NE(diag.err.find(session::kColourRefusal), std::string::npos) << diag.err;
  auto info = test::runBlurmatch({"info", (dir / "s").string(), "--contact-sheet", (dir / "sheet.png").string()});
  EXPECT_EQ(info.exitCode, 0) << info.err << info.out;
  EXPECT_NE(info.out.find(format), std::string::npos) << info.out;
  auto sheet = readPngInfo(dir / "sheet.png");
  ASSERT_TRUE(sheet.hasValue()) << sheet.status().message();
  EXPECT_EQ(sheet->channels, 3);
}

INSTANTIATE_TEST_SUITE_P(Formats, ColourCapture,
                         ::testing::Values("BayerRG8", "BayerGR8", "BayerGB8", "BayerBG8", "RGB8"));

// `run` estimates every frame as it comes: a colour camera is refused once its
// format is read back, before a session is written (no mosaic estimated as grey).
TEST(ColourRun, RunRefusesAColourCameraBeforeWritingAnything) {
  if (!test::programExists("arv-fake-gv-camera-0.8")) GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed";
  const std::string skip = test::prepareLoopbackAddress(kFakeAddress);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child fake({"arv-fake-gv-camera-0.8", "-i", kFakeAddress, "-s", "GV151"});
  ASSERT_TRUE(fake.started());
  ASSERT_TRUE(test::waitForCamera(kFakeAddress, 5));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", rigFor("Aravis-Fake-GV151", "BayerRG8", "trigger: {backend: none}\n"));
  auto r = test::runBlurmatch({"run", "--rig", (dir / "rig.yaml").string(), "--headless", "--frames", "3", "--out",
                               (dir / "out").string()});
  EXPECT_NE(r.exitCode, 0) << r.out;
  EXPECT_NE(r.err.find(session::kColourRefusal), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "session" / "frames.jsonl"));
}

// Our simulated camera in colour: the mosaic of its neutral render is the grey
// render itself (10 and 12 bits: in their top bits), RGB8's three channels are
// equal to it; over GigE Vision with chunks (each frame's exposure) and packets
// lost and resent.
class SimColourCapture : public ::testing::TestWithParam<const char*> {};

TEST_P(SimColourCapture, MosaicIsTheGreyRenderWithChunksAndResend) {
  const std::string skip = test::prepareLoopbackAddress(kSimAddress);
  if (!skip.empty()) GTEST_SKIP() << skip;
  const std::string format = GetParam();
  const int bits = format.find("16") != std::string::npos   ? 16
                   : format.find("12") != std::string::npos ? 12
                   : format.find("10") != std::string::npos ? 10
                                                            : 8;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", std::to_string(kWidth) + "x" + std::to_string(kHeight),
                   "--address", kSimAddress, "--serial", "SIMC152", "--lost-packets", "0.1",
                   "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(kSimAddress, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml",
                  rigFor("Blurmatch-SimCam-SIMC152", format,
                         "  exposure_us: 2000\n  packet_size: 576\n  trigger: {mode: on, source: Line1}\n"
                         "trigger: {backend: sim, rate_hz: 30, pulse_width_us: 100}\n"));
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "6", "--out",
                               (dir / "s").string()});
  // A frame may still lose a packet its resend lost too (exit 3: completed with losses).
  ASSERT_TRUE(r.exitCode == 0 || r.exitCode == 3) << r.err << r.out;
  session::ReadOptions options;
  options.colour = true;
  auto s = session::SessionReader::open(dir / "s", options);
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  EXPECT_EQ(s->info().camera.pixelFormat, format);
  EXPECT_EQ(s->info().camera.bitDepth, bits);
  ASSERT_TRUE(s->info().camera.extra.contains("white_balance")) << s->info().camera.extra.dump();
  EXPECT_EQ(s->info().camera.extra["white_balance"], nlohmann::json::array({1.0, 1.0}));
  const auto& stats = s->info().extra["stream_stats"];
  EXPECT_GT(stats["resent_packets"].get<int64_t>(), 0) << stats.dump();

  // The grey frames the camera renders (64 positions of its bar).
  hwsim::PatternFrameSource source(kWidth, kHeight, 8);
  std::vector<cv::Mat> greys;
  for (int i = 0; i < source.frameCount(); ++i) {
    auto g = source.render(i, 2000);
    ASSERT_TRUE(g.hasValue()) << g.status().message();
    cv::Mat m = *g;
    // 16 bits span the range; 10 and 12 hold the 8-bit render in their top bits, unscaled.
    if (bits == 16) m.convertTo(m, CV_16U, 257.0);
    else if (bits > 8) m.convertTo(m, CV_16U, double(1 << (bits - 8)));
    greys.push_back(m);
  }
  ASSERT_EQ(s->frames().size(), 6u);
  int ok = 0;
  for (const auto& f : s->frames()) {
    if (f.status != "ok") continue;
    ++ok;
    ASSERT_TRUE(f.extra.contains("chunk")) << f.index;
    EXPECT_EQ(f.extra["chunk"]["exposure_us"].get<double>(), 2000.0);
    auto image = s->loadImage(f);
    ASSERT_TRUE(image.hasValue()) << image.status().message();
    std::vector<cv::Mat> planes;
    cv::split(*image, planes);
    ASSERT_EQ(static_cast<int>(planes.size()), format == "RGB8" ? 3 : 1);
    bool matched = false;
    for (const auto& g : greys) {
      bool all = true;
      for (const auto& p : planes) all = all && p.type() == g.type() && cv::countNonZero(p != g) == 0;
      matched = matched || all;
    }
    EXPECT_TRUE(matched) << format << " frame " << f.index << " is no grey render of the camera's";
  }
  EXPECT_GE(ok, 4) << r.out;
}

INSTANTIATE_TEST_SUITE_P(Formats, SimColourCapture,
                         ::testing::Values("BayerRG8", "BayerGR8", "BayerGB8", "BayerBG8", "BayerRG10", "BayerGB12",
                                           "BayerRG16", "BayerGR16", "BayerGB16", "BayerBG16", "RGB8"));

}  // namespace
}  // namespace blurmatch

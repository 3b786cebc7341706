// The stream paths a real rig lives on, through Aravis on loopback against
// hw_sim's own GigE Vision device: packets lost on
// the link and recovered by resend requests; GenICam chunk data (ExposureTime,
// Timestamp, FrameID, Gain) recorded per frame with its source; the firmware
// fault of chunks that lag their frame by one, reported and not used.
#include <cmath>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "session/session.h"
#include "tests/integration/motion_scene.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace {

std::string freeRunRig(const std::string& serial, int width, int height, double rateHz) {
  return "camera:\n  device_id: Blurmatch-SimCam-" + serial + "\n  width: " + std::to_string(width) +
         "\n  height: " + std::to_string(height) + "\n  exposure_us: 2000\n  frame_rate_hz: " +
         std::to_string(rateHz) + "\n  trigger: {mode: off}\ntrigger: {backend: none}\n";
}

// 1 % of the packets of 500 frames of 1024x768 Mono8 (577 packets a frame, so
// nearly every frame loses some) dropped, resends too: the host asks again for
// what is missing and the camera answers from its frame memory.
TEST(CameraStream, ResendRecoversOnePercentPacketLoss) {
  const std::string address = "127.0.0.61";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "1024x768", "--address", address, "--serial", "SIML61",
                   "--lost-packets", "0.01", "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", freeRunRig("SIML61", 1024, 768, 50));
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "500", "--out", (dir / "s").string()});
  ASSERT_TRUE(r.exitCode == 0 || r.exitCode == 3) << r.err;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_EQ(s->frames().size(), 500u);
  int ok = 0;
  for (const auto& f : s->frames()) ok += f.status == "ok";
  const auto& st = s->info().extra["stream_stats"];
  std::printf("1 %% of packets dropped, resend on: %d of 500 frames ok; %lld packets resent, %lld requested, %lld "
              "missing after resends\n",
              ok, (long long)st["resent_packets"].get<int64_t>(), (long long)st["resend_requests"].get<int64_t>(),
              (long long)st["missing_packets"].get<int64_t>());
  EXPECT_GE(ok, 495) << "at least 99 % of the frames whole";
  // About 1 % of 500 x 577 packets were dropped, and as many resent.
  EXPECT_GT(st["resent_packets"].get<int64_t>(), 1500) << st.dump();
  EXPECT_LT(st["resent_packets"].get<int64_t>(), 5000) << st.dump();
  EXPECT_NE(r.out.find("resent on request"), std::string::npos) << r.out;
  EXPECT_EQ(r.exitCode == 0, ok == 500) << "exit status 3 exactly when a frame was lost: " << r.out;
}

// A sequencer camera: each frame at its own exposure, which only the frame's
// chunk tells. The default scene's 12 frames have exposures from 4 to 16 ms.
TEST(CameraStream, ChunkDataGivesEachFramesOwnExposureTimestampAndId) {
  const std::string address = "127.0.0.62";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--address", address, "--serial", "SIML62", "--sequencer"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 20));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", freeRunRig("SIML62", 640, 480, 10));
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "24", "--out", (dir / "s").string()});
  ASSERT_TRUE(r.exitCode == 0 || r.exitCode == 3) << r.err;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  const auto& readBack = s->info().extra["acquisition"]["read_back"];
  EXPECT_EQ(readBack["chunk_exposure"], true) << readBack.dump();
  // The default scene's exposures, in its frame order (config/scenes/default.yaml).
  const double sceneExposure[12] = {8000, 8000, 8000, 8000, 4000, 8000, 8000, 8000, 12000, 8000, 16000, 8000};
  int checked = 0;
  std::set<double> seen;
  for (const auto& f : s->frames()) {
    if (f.status != "ok") continue;
    ASSERT_TRUE(f.extra.contains("chunk")) << "line " << f.index;
    const auto& c = f.extra["chunk"];
    ASSERT_TRUE(c.contains("exposure_us") && c.contains("timestamp_ns") && c.contains("frame_id") &&
                c.contains("gain_db"))
        << c.dump();
    EXPECT_EQ(f.extra["exposure_source"], "chunk");
    EXPECT_EQ(f.extra["timestamp_source"], "chunk");
    ASSERT_TRUE(f.exposureUs && f.timestampNs);
    EXPECT_EQ(*f.exposureUs, c["exposure_us"].get<double>());
    EXPECT_EQ(*f.timestampNs, c["timestamp_ns"].get<int64_t>()) << "the chunk's timestamp is the frame's own";
    // The camera's frame counter names the scene frame it served (from 1).
    const int64_t counter = c["frame_id"].get<int64_t>();
    ASSERT_GE(counter, 1);
    EXPECT_EQ(c["exposure_us"].get<double>(), sceneExposure[(counter - 1) % 12]) << "frame counter " << counter;
    EXPECT_EQ(c["gain_db"].get<double>(), 0.0);
    EXPECT_FALSE(f.extra.contains("chunk_lags_frame"));
    seen.insert(*f.exposureUs);
    ++checked;
  }
  EXPECT_GE(checked, 22);
  EXPECT_GE(seen.size(), 3u) << "the exposures vary frame by frame";
  EXPECT_EQ(s->info().extra["stream_stats"]["chunks"]["lagging_by_one"].get<int64_t>(), 0);
}

// The firmware fault: every frame's chunks are the frame before's. Detected
// from ChunkTimestamp, reported, and the read-back exposure used instead, so
// that a one-frame lag is never fitted as an exposure offset.
TEST(CameraStream, ChunksThatLagTheirFrameByOneAreReportedAndNotUsed) {
  const std::string address = "127.0.0.63";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIML63",
                   "--chunk-lag", "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", freeRunRig("SIML63", 320, 240, 30));
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "30", "--out", (dir / "s").string()});
  ASSERT_TRUE(r.exitCode == 0 || r.exitCode == 3) << r.err;
  EXPECT_NE(r.out.find("chunk data lags its frame by one"), std::string::npos) << r.out;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  int lagging = 0;
  for (const auto& f : s->frames()) {
    if (f.status != "ok" || !f.extra.contains("chunk_lags_frame")) continue;
    ++lagging;
    EXPECT_EQ(f.extra["exposure_source"], "read_back");
    EXPECT_EQ(f.extra["timestamp_source"], "stream");
    EXPECT_NE(f.extra["chunk"]["timestamp_ns"].get<int64_t>(), *f.timestampNs);
  }
  EXPECT_GE(lagging, 25);
  const auto& chunks = s->info().extra["stream_stats"]["chunks"];
  EXPECT_EQ(chunks["lagging_by_one"].get<int64_t>(), lagging) << chunks.dump();
  EXPECT_EQ(chunks["aligned"].get<int64_t>(), 1) << "only the first frame, which has no frame before: " << chunks.dump();
}

// PTP where the camera has GevIEEE1588: `doctor` shows its state, and a
// capture records it in session.json (acquisition.read_back.ptp).
TEST(CameraStream, DoctorAndCaptureShowThePtpStateOfACameraThatHasIt) {
  if (!test::programExists("arv-tool-0.8")) GTEST_SKIP() << "arv-tool-0.8 not installed (aravis-tools)";
  const std::string address = "127.0.0.64";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIML64"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  auto clockOf = [](const nlohmann::json& doctor) {
    for (const auto& c : doctor["camera_clocks"])
      if (c["camera"] == "Blurmatch-SimCam-SIML64") return c;
    return nlohmann::json();
  };
  auto before = test::runBlurmatch({"doctor", "--json"});
  ASSERT_EQ(before.exitCode, 0) << before.err;
  const auto off = clockOf(nlohmann::json::parse(before.out));
  ASSERT_TRUE(off.is_object()) << before.out;
  EXPECT_EQ(off["ptp"]["enabled"], false);
  EXPECT_EQ(off["ptp"]["status"], "Disabled");
  EXPECT_NE(off["reading"].get<std::string>().find("turn it on"), std::string::npos);
  // Turned on from outside, as a lab's own tool would.
  auto on = test::runProgram({"arv-tool-0.8", "-a", address, "control", "GevIEEE1588=true"});
  ASSERT_EQ(on.exitCode, 0) << on.err;
  auto after = test::runBlurmatch({"doctor", "--json"});
  const auto master = clockOf(nlohmann::json::parse(after.out));
  EXPECT_EQ(master["ptp"]["enabled"], true);
  EXPECT_EQ(master["ptp"]["status"], "Master") << "alone on its link, its clock is the master";
  test::TempDir dir;
  auto r = test::runBlurmatch({"capture", "--camera", "Blurmatch-SimCam-SIML64", "--frames", "5", "--out",
                               (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s) << s.status().message();
  const auto& ptp = s->info().extra["acquisition"]["read_back"]["ptp"];
  EXPECT_EQ(ptp["enabled"], true) << ptp.dump();
  EXPECT_EQ(ptp["status"], "Master") << ptp.dump();
}

// The strobe line (the camera's ExposureActive read back on an input): each
// triggered frame gets the exposure as measured on the wire, start and end.
TEST(CameraStream, AStrobeLineGivesEachFrameItsMeasuredExposure) {
  const std::string address = "127.0.0.65";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "640x480", "--address", address, "--serial", "SIML65",
                   "--prerender-exposure", "3000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml",
                  "camera: {device_id: Blurmatch-SimCam-SIML65, width: 640, height: 480, exposure_us: 3000}\n"
                  "trigger: {backend: sim, rate_hz: 30, strobe_line: 5}\n");
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "60", "--out", (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s) << s.status().message();
  int measured = 0;
  for (const auto& f : s->frames()) {
    ASSERT_EQ(f.status, "ok");
    ASSERT_TRUE(f.extra.contains("strobe")) << "frame " << f.index;
    const auto& st = f.extra["strobe"];
    EXPECT_EQ(st["start_ns"].get<int64_t>(), *f.timestampNs) << "the exposure starts at the frame's timestamp";
    EXPECT_NEAR(st["exposure_us"].get<double>(), 3000.0, 0.01);
    EXPECT_EQ(st["end_ns"].get<int64_t>() - st["start_ns"].get<int64_t>(), 3'000'000);
    ++measured;
  }
  EXPECT_EQ(measured, 60);
  EXPECT_EQ(s->info().extra["stream_stats"]["strobes"]["matched"].get<int64_t>(), 60);
}

// The camera's own per-frame exposure, end to end: a sequencer camera serving
// a marker sliding at 0.5 m/s, each frame at its own exposure (3 to 13 ms) and
// with a hidden exposure offset of 4 ms (the sensor integrates longer than it
// says); captured on the trigger at the scene's 25 Hz with chunk data, then
// `diagnose --motion exposure` on the session: it uses the chunk exposures and
// still names the offset.
TEST(CameraStream, DiagnoseUsesTheChunkExposuresOfACapturedSessionAndNamesAHiddenOffset) {
  const std::string address = "127.0.0.66";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::TempDir dir;
  test::writeText(dir / "scene.yaml",
                  test::slidingMarkerScene("chunk_motion", "{exposure_offset: {offset_us: 4000}}"));
  test::writeText(dir / "calibration.yaml",
                  "image_width: 320\nimage_height: 240\n"
                  "camera_matrix: {rows: 3, cols: 3, data: [400, 0, 159.5, 0, 400, 119.5, 0, 0, 1]}\n"
                  "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n");
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--scene", (dir / "scene.yaml").string(), "--address", address,
                   "--serial", "SIML66", "--sequencer", "--prerender"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 30));
  test::writeText(dir / "rig.yaml",
                  "camera:\n  device_id: Blurmatch-SimCam-SIML66\n  width: 320\n  height: 240\n  exposure_us: 3000\n"
                  "  calibration: " + (dir / "calibration.yaml").string() + "\n"
                  "trigger: {backend: sim, rate_hz: 25}\nmarker: {size_m: 0.10, id: 21}\n");
  auto r = test::runBlurmatch(
      {"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "6", "--out", (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.out << r.err;
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s) << s.status().message();
  const double sceneExposure[6] = {3000, 5000, 7000, 9000, 11000, 13000};
  for (size_t i = 0; i < 6; ++i) {
    const auto& f = s->frames()[i];
    ASSERT_EQ(f.status, "ok");
    EXPECT_EQ(f.extra["exposure_source"], "chunk");
    EXPECT_EQ(*f.exposureUs, sceneExposure[i]) << "frame " << i << ": the camera's own exposure, not the rig's 3000";
  }
  auto d = test::runBlurmatch({"diagnose", (dir / "s").string(), "--motion", "exposure", "--json", "-"});
  ASSERT_EQ(d.exitCode, 0) << d.err;
  const auto j = nlohmann::json::parse(d.out);
  EXPECT_EQ(j["verdict"]["missing_effect"], "exposure_offset") << j["verdict"]["reason"];
  ASSERT_FALSE(j["candidates"].empty());
  EXPECT_EQ(j["candidates"][0]["effect"], "exposure_offset");
  EXPECT_NEAR(j["candidates"][0]["params"]["offset_us"].get<double>(), 4000.0, 400.0);
  std::printf("captured through the camera: exposure offset %.0f us found (hidden: 4000 us)\n",
              j["candidates"][0]["params"]["offset_us"].get<double>());
}

}  // namespace
}  // namespace blurmatch

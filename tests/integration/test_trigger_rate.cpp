// Every trigger answered: triggered captures of 300 triggers at
// 1024x768 Mono8 from our simulated camera through Aravis on loopback, at the rig
// template's 30 Hz and at 100 Hz, five runs in a row on one camera: every trigger
// matched to its frame, none missing, and no frame of one run's triggers leaking
// into the next.
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "session/session.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace {

void captureEveryTrigger(const std::string& address, const std::string& serial, double rateHz) {
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "1024x768", "--address", address, "--serial", serial});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  const std::string rate = std::to_string(static_cast<int>(rateHz));
  test::writeText(dir / "rig.yaml", "camera:\n  device_id: Blurmatch-SimCam-" + serial +
                                        "\n  width: 1024\n  height: 768\n  exposure_us: 2000\n  frame_rate_hz: " + rate +
                                        "\n  trigger: {mode: on, source: Line1}\n"
                                        "trigger: {backend: sim, rate_hz: " + rate + ", pulse_width_us: 100}\n");
  for (int run = 0; run < 5; ++run) {
    SCOPED_TRACE("run " + std::to_string(run) + " at " + rate + " Hz");
    const auto out = dir / ("s" + std::to_string(run));
    auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "300", "--out", out.string()});
    std::printf("%.0f Hz, run %d: %s", rateHz, run, r.out.c_str());
    ASSERT_EQ(r.exitCode, 0) << r.err;
    EXPECT_NE(r.out.find("300 frames (300 ok, 0 incomplete, 0 missing, 0 dropped)"), std::string::npos) << r.out;
    auto s = session::SessionReader::open(out);
    ASSERT_TRUE(s) << s.status().toString();
    ASSERT_EQ(s->frames().size(), 300u);
    for (size_t i = 0; i < 300; ++i) {
      const auto& f = s->frames()[i];
      EXPECT_EQ(f.status, "ok") << "frame " << i;
      // The i-th trigger of this run, not one left over from the run before.
      ASSERT_TRUE(f.triggerIndex) << "frame " << i;
      EXPECT_EQ(*f.triggerIndex, static_cast<int64_t>(i)) << "frame " << i;
    }
  }
}

TEST(TriggerRate, EveryTriggerAt30HzIsAnsweredInFiveRunsInARow) { captureEveryTrigger("127.0.0.51", "RATE30", 30); }

TEST(TriggerRate, EveryTriggerAt100HzIsAnsweredInFiveRunsInARow) { captureEveryTrigger("127.0.0.52", "RATE100", 100); }

// No inherited camera state: a plain free-run capture right after a triggered one
// (the camera left in TriggerMode On) records frames, sets TriggerMode Off, and
// session.json holds what the camera was read back to run with.
TEST(TriggerRate, AFreeRunCaptureRightAfterATriggeredOneRecords) {
  const std::string address = "127.0.0.54";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "FREE54"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", "camera:\n  device_id: Blurmatch-SimCam-FREE54\n  width: 320\n  height: 240\n"
                                    "  trigger: {mode: on, source: Line1}\ntrigger: {backend: sim, rate_hz: 30}\n");
  auto triggered = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "20", "--out",
                                       (dir / "t").string()});
  ASSERT_EQ(triggered.exitCode, 0) << triggered.err;
  auto freeRun = test::runProgram({"timeout", "-s", "KILL", "30", BLURMATCH_BINARY, "capture", "--camera",
                                   "Blurmatch-SimCam-FREE54", "--frames", "20", "--out", (dir / "f").string()});
  ASSERT_EQ(freeRun.exitCode, 0) << freeRun.out << freeRun.err;
  EXPECT_NE(freeRun.out.find("20 frames (20 ok"), std::string::npos) << freeRun.out;
  auto s = session::SessionReader::open(dir / "f");
  ASSERT_TRUE(s) << s.status().toString();
  const auto& readBack = s->info().extra["acquisition"]["read_back"];
  EXPECT_EQ(readBack["trigger_mode"], "Off") << readBack.dump();
  EXPECT_EQ(readBack["width"], 320);
  EXPECT_EQ(readBack["pixel_format"], "Mono8");
  EXPECT_TRUE(readBack["exposure_us"].is_number()) << readBack.dump();
  ASSERT_TRUE(readBack.contains("ptp"));
  // The simulated camera has IEEE 1588, off unless turned on (test_camera_stream.cpp turns it on).
  EXPECT_EQ(readBack["ptp"]["enabled"], false) << readBack.dump();
  EXPECT_EQ(readBack["ptp"]["status"], "Disabled") << readBack.dump();
}

// The first frame of a free-run capture is as good as the rest: twenty captures in
// a row from one camera, the stock fake and ours, each first frame ok.
void firstFrameOkInTwentyCaptures(const std::vector<std::string>& cameraArgv, const std::string& address,
                                  const std::string& deviceId) {
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child camera(cameraArgv);
  ASSERT_TRUE(camera.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  int firstOk = 0;
  for (int run = 0; run < 20; ++run) {
    const auto out = dir / ("f" + std::to_string(run));
    auto r = test::runProgram({"timeout", "-s", "KILL", "30", BLURMATCH_BINARY, "capture", "--camera", deviceId,
                               "--frames", "3", "--out", out.string()});
    EXPECT_EQ(r.exitCode, 0) << "run " << run << ": " << r.out << r.err;
    auto s = session::SessionReader::open(out);
    ASSERT_TRUE(s) << s.status().toString();
    ASSERT_FALSE(s->frames().empty());
    if (s->frames().front().status == "ok") ++firstOk;
    else ADD_FAILURE() << "run " << run << ": first frame " << s->frames().front().status;
  }
  std::printf("%s: first frame ok in %d of 20 free-run captures\n", deviceId.c_str(), firstOk);
}

TEST(TriggerRate, TheFirstFreeRunFrameIsOkInTwentyCapturesOfTheStockFake) {
  if (!test::programExists("arv-fake-gv-camera-0.8")) GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed";
  firstFrameOkInTwentyCaptures({"arv-fake-gv-camera-0.8", "-i", "127.0.0.55", "-s", "GV55"}, "127.0.0.55",
                               "Aravis-Fake-GV55");
}

TEST(TriggerRate, TheFirstFreeRunFrameIsOkInTwentyCapturesOfOurs) {
  firstFrameOkInTwentyCaptures({BLURMATCH_BINARY, "sim-camera", "--pattern", "1024x768", "--address", "127.0.0.56",
                                "--serial", "FIRST56"},
                               "127.0.0.56", "Blurmatch-SimCam-FIRST56");
}

}  // namespace
}  // namespace blurmatch

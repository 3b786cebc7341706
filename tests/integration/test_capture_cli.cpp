// `blurmatch capture` against cameras in other processes: the stock Aravis
// fake camera (a camera we did not write) and `blurmatch sim-camera`, killed
// mid-capture.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include "session/session.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace test {

}  // namespace test
namespace {

TEST(CaptureCli, RecordsTheStockFakeCamera) {
  if (!test::programExists("arv-fake-gv-camera-0.8")) GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed (aravis-tools)";
  const std::string address = "127.0.0.31";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child fake({"arv-fake-gv-camera-0.8", "-i", address, "-s", "GV31"});
  ASSERT_TRUE(fake.started());
  ASSERT_TRUE(test::waitForCamera(address, 5));
  test::TempDir dir;
  auto r = test::runBlurmatch({"capture", "--camera", "Aravis-Fake-GV31", "--frames", "50", "--out", (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  EXPECT_EQ(s->info().source, "aravis:Aravis-Fake-GV31");
  EXPECT_FALSE(s->info().camera.intrinsics);
  ASSERT_TRUE(s->info().extra.contains("stream_stats"));
  EXPECT_GE(s->info().extra["stream_stats"]["completed"].get<int64_t>(), 50);
  // The camera's clock mapped to the host's: the fake camera stamps with the
  // host's clock, so the drift is ~0 and the residual the loopback's jitter.
  const auto& clock = s->info().extra["stream_stats"]["clock_mapping"];
  ASSERT_TRUE(clock.is_object()) << s->info().extra["stream_stats"].dump();
  EXPECT_GE(clock["frames"].get<int64_t>(), 40);
  EXPECT_LT(std::abs(clock["drift_ppm"].get<double>()), 1000.0);
  EXPECT_LT(clock["residual_rms_us"].get<double>(), 20000.0);
  ASSERT_EQ(s->frames().size(), 50u);
  for (size_t i = 0; i < 50; ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    ASSERT_TRUE(f.exposureUs);  // the stock camera's ExposureTimeAbs
    EXPECT_GT(*f.exposureUs, 0);
    if (i > 0 && f.timestampNs && s->frames()[i - 1].timestampNs) EXPECT_GT(*f.timestampNs, *s->frames()[i - 1].timestampNs);
  }
}

TEST(CaptureCli, CameraKilledMidCaptureEndsWithinTwoSecondsWithAValidSession) {
  const std::string address = "127.0.0.32";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIMK32",
                   "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml",
                  "camera:\n  device_id: Blurmatch-SimCam-SIMK32\n  width: 320\n  height: 240\n  exposure_us: 2000\n"
                  "  trigger: {mode: on, source: Line1}\ntrigger: {backend: sim, rate_hz: 30, pulse_width_us: 100}\n");
  std::thread killer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    sim.kill(SIGKILL);
  });
  auto t0 = std::chrono::steady_clock::now();
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--duration", "20", "--out",
                               (dir / "s").string()});
  double tookS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  killer.join();
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("stopped answering"), std::string::npos) << r.err;
  // The detection delay the backend measured: last sign of life -> error.
  std::string err = r.err;
  auto at = err.find("reply for ");
  ASSERT_NE(at, std::string::npos) << err;
  int silentMs = std::stoi(err.substr(at + 10));
  EXPECT_LT(silentMs, 2000) << err;
  std::printf("camera loss reported after %d ms of silence; the capture process ended %.2f s after the kill\n",
              silentMs, tookS - 1.5);
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_GT(s->frames().size(), 10u);
  int64_t ok = 0, missing = 0;
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    ASSERT_TRUE(f.triggerIndex) << "line " << i;
    EXPECT_EQ(*f.triggerIndex, static_cast<int64_t>(i)) << "every trigger has its line, in order";
    if (f.status == "ok") {
      ++ok;
      EXPECT_TRUE(s->loadImage(f).hasValue());
    }
    if (f.status == "missing") {
      ++missing;
      EXPECT_FALSE(f.file);
    }
  }
  EXPECT_GT(ok, 10);
  EXPECT_GT(missing, 0) << "triggers after the kill are recorded as missing";
  EXPECT_EQ(s->info().extra["stream_stats"]["stopped_by"], "camera_lost");
}

// Every line of a triggered session answers trigger i on line i; returns the
// trigger timestamps of the ok lines.
std::vector<int64_t> checkTriggerLines(const session::SessionReader& s) {
  std::vector<int64_t> okTriggerNs;
  for (size_t i = 0; i < s.frames().size(); ++i) {
    const auto& f = s.frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    if (!f.triggerIndex) {
      ADD_FAILURE() << "line " << i << " (" << f.status << ") has no trigger_index";
      continue;
    }
    EXPECT_EQ(*f.triggerIndex, static_cast<int64_t>(i)) << "every trigger has its line, in order";
    if (f.status == "ok" && f.extra.contains("trigger_timestamp_ns"))
      okTriggerNs.push_back(f.extra["trigger_timestamp_ns"].get<int64_t>());
  }
  return okTriggerNs;
}

int64_t realtimeNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

TEST(CaptureCli, ReconnectResumesWhenTheCameraComesBack) {
  const std::string address = "127.0.0.33";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  const std::vector<std::string> simArgs = {BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address",
                                            address, "--serial", "SIMR33", "--prerender-exposure", "2000"};
  auto sim = std::make_unique<test::Child>(simArgs);
  ASSERT_TRUE(sim->started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml",
                  "camera:\n  device_id: Blurmatch-SimCam-SIMR33\n  width: 320\n  height: 240\n  exposure_us: 2000\n"
                  "  trigger: {mode: on, source: Line1}\ntrigger: {backend: sim, rate_hz: 30, pulse_width_us: 100}\n");
  int64_t restartedNs = 0;
  bool restarted = false;
  std::thread chaos([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    sim->kill(SIGKILL);
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    sim = std::make_unique<test::Child>(simArgs);
    restarted = sim->started() && test::waitForCamera(address, 10);
    restartedNs = realtimeNowNs();
  });
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--duration", "7", "--reconnect",
                               "--out", (dir / "s").string()});
  chaos.join();
  ASSERT_TRUE(restarted);
  EXPECT_EQ(r.exitCode, 3) << "complete, with the triggers of the outage lost: " << r.err;
  EXPECT_NE(r.out.find("completed with losses: "), std::string::npos) << r.out;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  const auto& stats = s->info().extra["stream_stats"];
  EXPECT_GE(stats["reconnects"].get<int64_t>(), 1) << stats.dump();
  EXPECT_EQ(stats["stopped_by"], "limit");
  auto okTriggers = checkTriggerLines(*s);
  int64_t before = 0, after = 0, missing = 0;
  for (int64_t t : okTriggers) (t < restartedNs ? before : after) += 1;
  for (const auto& f : s->frames()) missing += f.status == "missing" ? 1 : 0;
  EXPECT_GT(before, 10) << "frames before the kill";
  EXPECT_GT(after, 10) << "capture resumed: frames after the camera came back";
  EXPECT_GT(missing, 0) << "triggers while the camera was away are missing";
  std::printf("reconnect: %lld ok frames before the kill, %lld after the restart, %lld missing\n", (long long)before,
              (long long)after, (long long)missing);
}

TEST(CaptureCli, AFullDiskStopsTheCaptureWithAValidSession) {
  const std::string address = "127.0.0.34";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  if (!test::programExists("prlimit")) GTEST_SKIP() << "prlimit (util-linux) not installed";
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIMD34",
                   "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  // RLIMIT_FSIZE: a write past 20 kB fails with EFBIG, as on a full disk
  // (SIGXFSZ ignored, as the shell's trap leaves it across exec).
  const std::string cmd = std::string("trap '' XFSZ; exec prlimit --fsize=20000 ") + BLURMATCH_BINARY +
                          " capture --camera Blurmatch-SimCam-SIMD34 --frames 2000 --out " + (dir / "s").string();
  auto r = test::runProgram({"sh", "-c", cmd});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("not written"), std::string::npos) << r.err;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_GT(s->frames().size(), 5u);
  EXPECT_LT(s->frames().size(), 2000u);
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    if (f.status == "ok") EXPECT_TRUE(s->loadImage(f).hasValue()) << "line " << i;
  }
  std::printf("full disk: stopped after %zu lines: %s\n", s->frames().size(), r.err.c_str());
}

// SIGTERM and Ctrl-C while recording: the capture stops, and the session is
// closed properly (not marked incomplete), every line naming a readable frame.
TEST(CaptureCli, SigtermOrCtrlCStopsTheCaptureWithAClosedSession) {
  const std::string address = "127.0.0.35";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIMD35",
                   "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  for (int sig : {SIGTERM, SIGINT}) {
    test::TempDir dir;
    const auto out = dir / "s";
    test::Child capture({BLURMATCH_BINARY, "capture", "--camera", "Blurmatch-SimCam-SIMD35", "--frames", "100000",
                         "--out", out.string()});
    ASSERT_TRUE(capture.started());
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    auto lines = [&] {
      std::error_code ec;
      return std::filesystem::exists(out / "frames.jsonl") ? std::filesystem::file_size(out / "frames.jsonl", ec) : std::uintmax_t{0};
    };
    while (lines() < 2000 && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const int status = capture.kill(sig);
    ASSERT_TRUE(WIFEXITED(status)) << "signal " << sig << " killed it instead of stopping it";
    auto s = session::SessionReader::open(out, {true});
    ASSERT_TRUE(s.hasValue()) << s.status().message();
    EXPECT_TRUE(s->warnings().empty()) << "signal " << sig << ": " << s->warnings().front();
    ASSERT_GT(s->frames().size(), 5u);
    for (const auto& f : s->frames())
      if (f.status == "ok") EXPECT_TRUE(s->loadImage(f).hasValue()) << "frame " << f.index;
    auto info = test::runBlurmatch({"info", out.string()});
    EXPECT_EQ(info.out.find("INCOMPLETE"), std::string::npos) << info.out;
  }
}

// The fake engine cannot resend, so with 1 % of its packets dropped the figure
// is the accounting: every frame it sent is a line (ok, or incomplete with its
// buffer status), the indices contiguous, no frame id skipped without a
// `missing` line, and the session's stream statistics agreeing with the lines.
//
// A frame that lost packets can arrive after later ones (Aravis holds it while
// it asks for resends), so lines are in arrival order and a skipped id becomes
// a `missing` line only when it has not come within 2 s.
TEST(CaptureCli, DroppedPacketsAreAccountedFrameByFrame) {
  const std::string address = "127.0.0.43";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child sim({BLURMATCH_BINARY, "sim-camera", "--pattern", "320x240", "--address", address, "--serial", "SIML43",
                   "--lost-packets", "0.01", "--no-resend", "--prerender-exposure", "2000"});
  ASSERT_TRUE(sim.started());
  ASSERT_TRUE(test::waitForCamera(address, 10));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml",
                  "camera:\n  device_id: Blurmatch-SimCam-SIML43\n  width: 320\n  height: 240\n  exposure_us: 2000\n"
                  "  frame_rate_hz: 50\n  trigger: {mode: off}\ntrigger: {backend: none}\n");
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--frames", "200", "--out",
                               (dir / "s").string()});
  ASSERT_EQ(r.exitCode, 3) << "frames lost packets: completed with losses. " << r.err;
  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_EQ(s->frames().size(), 200u);
  // A camera without packet resend (test_camera_stream.cpp has the one with):
  // a frame that lost packets ends as `incomplete` or, when Aravis gave up
  // waiting for the packets, as `timeout`.
  int64_t ok = 0, incomplete = 0, timeout = 0, missing = 0;
  // Each frame id once; together a contiguous run (GigE Vision block ids are
  // 16 bits and skip 0 when they wrap: unwrapped here).
  std::set<int64_t> ids;
  std::optional<int64_t> previous;  // unwrapped
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    EXPECT_EQ(f.index, static_cast<int64_t>(i));
    ASSERT_TRUE(f.extra.contains("frame_id")) << "line " << i;
    int64_t id = f.extra["frame_id"].get<int64_t>();
    EXPECT_NE(id, 0) << "line " << i;
    // The unwrapped id nearest to the previous line's (ids repeat every 65535).
    if (previous) id += 65535 * static_cast<int64_t>(std::llround(static_cast<double>(*previous - id) / 65535.0));
    previous = id;
    EXPECT_TRUE(ids.insert(id).second) << "line " << i << ": frame id " << id << " twice";
    if (f.status == "ok") {
      ++ok;
      EXPECT_TRUE(s->loadImage(f).hasValue());
    } else if (f.status == "incomplete" || f.status == "timeout") {
      ++(f.status == "timeout" ? timeout : incomplete);
      EXPECT_FALSE(f.file) << "a frame that lost packets keeps no image";
    } else if (f.status == "missing") {
      ++missing;
    } else {
      ADD_FAILURE() << "line " << i << ": status " << f.status;
    }
  }
  ASSERT_FALSE(ids.empty());
  EXPECT_EQ(*ids.rbegin() - *ids.begin() + 1, static_cast<int64_t>(ids.size())) << "a frame id skipped without a line";
  const auto& st = s->info().extra["stream_stats"];
  std::printf("1 %% packets dropped, 200 lines: %lld ok, %lld incomplete, %lld timeout, %lld missing; stream: "
              "completed %lld, failures %lld, timeouts %lld, missing packets %lld, resend requests %lld, "
              "discarded after stop %lld\n",
              (long long)ok, (long long)incomplete, (long long)timeout, (long long)missing,
              (long long)st["completed"].get<int64_t>(), (long long)st["failures"].get<int64_t>(),
              (long long)st["timeouts"].get<int64_t>(), (long long)st["missing_packets"].get<int64_t>(),
              (long long)st["resend_requests"].get<int64_t>(), (long long)st["discarded_after_stop"].get<int64_t>());
  EXPECT_GT(ok, 20);
  EXPECT_GT(incomplete + timeout, 5) << "at 1 % of about 55 packets a frame, a good part of the frames lose one";
  EXPECT_EQ(st["lines"]["ok"].get<int64_t>(), ok);
  EXPECT_EQ(st["lines"]["incomplete"].get<int64_t>(), incomplete);
  EXPECT_EQ(st["lines"]["other"].get<int64_t>(), timeout);
  EXPECT_EQ(st["lines"]["missing"].get<int64_t>(), missing);
  // Aravis' own counts agree with the lines: the frames it completed are the ok
  // lines, those it gave up on the timeout lines, but for the frames its stream
  // finished after the 200th line was written and before it was stopped (the
  // ones taken from the queue are counted as discarded; a few more are still
  // in Aravis' own output queue, at most its buffer pool of 16).
  const int64_t discarded = st["discarded_after_stop"].get<int64_t>();
  const int64_t afterStop = st["completed"].get<int64_t>() + st["timeouts"].get<int64_t>() - ok - timeout;
  EXPECT_GE(afterStop, discarded) << st.dump();
  EXPECT_LE(afterStop, discarded + 16) << st.dump();
  EXPECT_GE(st["completed"].get<int64_t>(), ok) << st.dump();
  EXPECT_GE(st["timeouts"].get<int64_t>(), timeout) << st.dump();
  EXPECT_GT(st["missing_packets"].get<int64_t>(), 0);
  EXPECT_EQ(st["resent_packets"].get<int64_t>(), 0) << "this camera does not resend";
}

}  // namespace
}  // namespace blurmatch

namespace blurmatch {
namespace {

// Nothing silent: the rig template's simulated trigger wired to a real
// camera (here the stock fake, waiting on Line0) records no frame; capture exits 1
// naming the cause instead of 0 with "0 matched".
TEST(CaptureCli, ASimulatedTriggerOnARealCameraFailsWithItsCause) {
  if (!test::programExists("arv-fake-gv-camera-0.8")) GTEST_SKIP() << "arv-fake-gv-camera-0.8 not installed (aravis-tools)";
  const std::string address = "127.0.0.53";
  std::string skip = test::prepareLoopbackAddress(address);
  if (!skip.empty()) GTEST_SKIP() << skip;
  test::Child fake({"arv-fake-gv-camera-0.8", "-i", address, "-s", "GV53"});
  ASSERT_TRUE(fake.started());
  ASSERT_TRUE(test::waitForCamera(address, 5));
  test::TempDir dir;
  test::writeText(dir / "rig.yaml", "camera:\n  device_id: Aravis-Fake-GV53\n  width: 512\n  height: 512\n"
                                    "  trigger: {mode: on, source: Line0}\ntrigger: {backend: sim, rate_hz: 30}\n");
  auto r = test::runBlurmatch({"capture", "--rig", (dir / "rig.yaml").string(), "--duration", "2", "--out",
                               (dir / "s").string()});
  EXPECT_EQ(r.exitCode, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("triggers was answered by a frame: trigger.backend is sim, which fires only blurmatch's "
                       "simulated camera"),
            std::string::npos)
      << r.err;
  // Said three times: by the rig file's check, by the watchdog while recording, and at the end.
  EXPECT_NE(r.err.find("rig.trigger.backend: sim fires only blurmatch's simulated camera"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("blurmatch capture: warning: no frame for "), std::string::npos) << r.err;
  // The session stays, valid, with every trigger's line.
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  EXPECT_GT(s->frames().size(), 30u);
  for (const auto& f : s->frames()) EXPECT_EQ(f.status, "missing");
}

}  // namespace
}  // namespace blurmatch

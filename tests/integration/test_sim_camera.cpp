// The simulated GigE Vision camera, in process, through the production path:
// Aravis discovery and control, GVSP stream, the sim trigger wire, capture
// into a session, read back with SessionReader.
#include <chrono>
#include <cstdio>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "acquisition/camera.h"
#include "acquisition/capture.h"
#include "acquisition/trigger.h"
#include "hw_sim/camera/sim_camera.h"
#include "session/session.h"
#include "tests/integration/test_capture_support.h"

namespace blurmatch {
namespace {

using namespace std::chrono_literals;

struct Served {
  std::unique_ptr<hwsim::SimCamera> camera;
  std::string skip;
};

Served serve(const std::string& address, const std::string& serial, std::vector<double> prerender) {
  Served s;
  s.skip = test::prepareLoopbackAddress(address);
  if (!s.skip.empty()) return s;
  hwsim::SimCameraOptions o;
  o.address = address;
  o.serial = serial;
  o.prerenderExposuresUs = std::move(prerender);
  auto cam = hwsim::SimCamera::start(std::make_unique<hwsim::PatternFrameSource>(320, 240), o);
  if (!cam) s.skip = cam.status().message();
  else s.camera = std::move(*cam);
  return s;
}

// The last line with an image.
int64_t lastFrameLine(const session::SessionReader& s) {
  for (int64_t i = static_cast<int64_t>(s.frames().size()) - 1; i >= 0; --i)
    if (s.frames()[static_cast<size_t>(i)].status == "ok") return i;
  return 0;
}

session::SessionInfo infoFor(const acquisition::CameraSettings& st, const std::string& id) {
  session::SessionInfo info;
  info.source = "aravis:" + id;
  info.camera.width = st.width;
  info.camera.height = st.height;
  info.camera.pixelFormat = st.pixelFormat;
  info.camera.bitDepth = st.bitDepth;
  return info;
}

TEST(SimCamera, ConfiguresThroughGenICamAndReportsAdjustments) {
  auto served = serve("127.0.0.21", "SIMT21", {});
  if (!served.camera) GTEST_SKIP() << served.skip;
  auto cam = acquisition::openCamera("aravis", "127.0.0.21");
  ASSERT_TRUE(cam.hasValue()) << cam.status().message();
  EXPECT_EQ((*cam)->identity().deviceId, "Blurmatch-SimCam-SIMT21");
  acquisition::CameraRequest r;
  r.exposureUs = 3;  // below the XML's 10 us minimum
  r.gainDb = 6;
  r.width = 200;
  r.trigger = acquisition::CameraRequest::Trigger{true, "Line1", "RisingEdge"};
  auto applied = (*cam)->configure(r);
  ASSERT_TRUE(applied.hasValue()) << applied.status().message();
  EXPECT_DOUBLE_EQ(*applied->settings.exposureUs, 10.0);
  EXPECT_DOUBLE_EQ(*applied->settings.gainDb, 6.0);
  EXPECT_EQ(applied->settings.width, 200);
  EXPECT_TRUE(applied->settings.triggered);
  EXPECT_EQ(applied->settings.triggerSource, "Line1");
  ASSERT_FALSE(applied->adjustments.empty());
  EXPECT_NE(applied->adjustments[0].find("ExposureTime"), std::string::npos) << applied->adjustments[0];
  r.trigger->source = "Line5";
  auto bad = (*cam)->configure(r);
  ASSERT_FALSE(bad.hasValue());
  EXPECT_NE(bad.status().message().find("Line1, Software"), std::string::npos) << bad.status().message();
}

TEST(SimCamera, TriggeredCaptureMatchesEveryTrigger) {
  auto served = serve("127.0.0.22", "SIMT22", {3000});
  if (!served.camera) GTEST_SKIP() << served.skip;
  auto opened = acquisition::openCamera("aravis", "Blurmatch-SimCam-SIMT22");
  ASSERT_TRUE(opened.hasValue()) << opened.status().message();
  std::unique_ptr<acquisition::CameraBackend> cam = std::move(*opened);
  acquisition::CameraRequest r;
  r.exposureUs = 3000;
  r.trigger = acquisition::CameraRequest::Trigger{true, "Line1", "RisingEdge"};
  auto applied = cam->configure(r);
  ASSERT_TRUE(applied.hasValue()) << applied.status().message();
  acquisition::TriggerOptions t;
  t.backend = "sim";
  t.simAddress = "127.0.0.22";
  auto trig = acquisition::createTrigger(t);
  ASSERT_TRUE(trig.hasValue()) << trig.status().message();
  test::TempDir dir;
  auto writer = session::SessionWriter::create(dir / "s", infoFor(applied->settings, cam->identity().deviceId));
  ASSERT_TRUE(writer.hasValue()) << writer.status().message();
  acquisition::CaptureOptions o;
  o.maxFrames = 50;
  o.triggerRateHz = 40;
  o.triggerWidthUs = 200;
  auto report = acquisition::runCapture(cam, trig->get(), **writer, o);
  ASSERT_TRUE(report.hasValue()) << report.status().message();
  ASSERT_TRUE((*writer)->close().isOk());
  EXPECT_EQ(report->lines, 50);

  // The contract, whatever the load: one line per trigger, in trigger order,
  // and each frame the camera made for one of these triggers on that
  // trigger's line. The camera side knows which edge each frame answered
  // (an edge that came while the previous one had not started its frame is
  // ignored, as a busy camera does: those, and only those, are missing).
  const auto cameraSide = served.camera->stats();
  const auto answeredList = served.camera->servedTriggerIndices();
  const std::set<int64_t> answered(answeredList.begin(), answeredList.end());
  EXPECT_EQ(report->untriggeredFrames, cameraSide.framesUntriggered);
  EXPECT_EQ(cameraSide.framesUntriggered, 0);

  auto s = session::SessionReader::open(dir / "s", {true});
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_EQ(s->frames().size(), 50u);
  std::optional<int64_t> lastTs;
  int64_t missing = 0, withFrame = 0;
  for (size_t i = 0; i < s->frames().size(); ++i) {
    const auto& f = s->frames()[i];
    const int64_t k = static_cast<int64_t>(i);
    EXPECT_EQ(f.index, k);
    ASSERT_TRUE(f.triggerIndex) << "line " << i << " (" << f.status << ") has no trigger_index";
    EXPECT_EQ(*f.triggerIndex, k) << "one line per trigger, in order";
    EXPECT_TRUE(f.status == "ok" || f.status == "missing" || f.status == "incomplete" || f.status == "timeout")
        << "line " << i << ": " << f.status;
    if (f.status == "missing") {
      ++missing;
      EXPECT_FALSE(f.file);
      EXPECT_EQ(answered.count(k), 0u) << "trigger " << k << ": the camera made its frame, the session lost it";
      continue;
    }
    ++withFrame;
    EXPECT_EQ(answered.count(k), 1u) << "trigger " << k << ": a frame attributed to a trigger the camera ignored";
    ASSERT_TRUE(f.timestampNs) << "line " << i;
    // The simulated camera's timestamp is the start of exposure, latched at the edge.
    ASSERT_TRUE(f.extra.contains("trigger_timestamp_ns")) << "line " << i;
    EXPECT_EQ(*f.timestampNs, f.extra["trigger_timestamp_ns"].get<int64_t>()) << "line " << i;
    if (lastTs) {
      EXPECT_GT(*f.timestampNs, *lastTs);
    }
    lastTs = f.timestampNs;
    if (f.status != "ok") continue;
    ASSERT_TRUE(f.exposureUs);
    EXPECT_DOUBLE_EQ(*f.exposureUs, 3000.0);
  }
  int64_t ignoredByCamera = 0;
  for (int64_t k = 0; k < 50; ++k) ignoredByCamera += answered.count(k) ? 0 : 1;
  EXPECT_EQ(missing, ignoredByCamera);
  EXPECT_EQ(report->missing, missing);
  EXPECT_EQ(report->ok + report->incomplete + report->otherStatus, withFrame);
  EXPECT_EQ(report->triggersMatched, withFrame);
  std::printf("50 triggers: %lld with a frame, %lld missing (the camera ignored %lld: %lld overruns in all)\n",
              (long long)withFrame, (long long)missing, (long long)ignoredByCamera,
              (long long)cameraSide.triggersOverrun);
  const auto& last = s->frames()[static_cast<size_t>(lastFrameLine(*s))];
  auto img = s->loadImage(last);
  ASSERT_TRUE(img.hasValue()) << img.status().message();
  EXPECT_EQ(img->cols, 320);
}

TEST(SimCamera, SoftwareTriggerMakesOneFrame) {
  auto served = serve("127.0.0.23", "SIMT23", {2000});
  if (!served.camera) GTEST_SKIP() << served.skip;
  auto cam = acquisition::openCamera("aravis", "127.0.0.23");
  ASSERT_TRUE(cam.hasValue()) << cam.status().message();
  acquisition::CameraRequest r;
  r.trigger = acquisition::CameraRequest::Trigger{true, "Software", "RisingEdge"};
  ASSERT_TRUE((*cam)->configure(r).hasValue());
  std::atomic<int> frames{0};
  ASSERT_TRUE((*cam)->start([&](acquisition::Frame&&) { ++frames; }, [](const Status&) {}).isOk());
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(frames.load(), 0);
  ASSERT_TRUE((*cam)->softwareTrigger().isOk());
  for (int i = 0; i < 100 && frames.load() == 0; ++i) std::this_thread::sleep_for(10ms);
  std::this_thread::sleep_for(100ms);
  (*cam)->stop();
  EXPECT_EQ(frames.load(), 1);
}

}  // namespace
}  // namespace blurmatch

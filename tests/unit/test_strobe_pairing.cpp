// Strobe pulses paired with their frames by timestamps and order alone
// (acquisition/strobe_matcher.h), whatever the threads' timing: first the
// pairing on its own, then a capture (acquisition/capture.h) whose strobe
// reader is starved, with events fed in the order a loaded machine gives
// them and no sleep in the test.
#include <filesystem>
#include <optional>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "acquisition/capture.h"
#include "acquisition/strobe_matcher.h"
#include "session/session.h"
#include "tests/support/test_support.h"

namespace blurmatch::acquisition {
namespace {

constexpr int64_t kMs = 1000000;
constexpr int64_t kPeriod = 33333333;  // 30 Hz
constexpr int64_t kT0 = 1700000000000 * kMs;

int64_t triggerAt(int k) { return kT0 + k * kPeriod; }
// The exposure of trigger k: 20 us after its edge, 3 ms long.
StrobePulse pulseOf(int k) { return {triggerAt(k) + 20000, 3 * kMs}; }
StrobeBatch batchOf(std::vector<int> ks) {
  StrobeBatch b;
  for (int k : ks) b.pulses.push_back(pulseOf(k));
  return b;
}

using Lines = PendingStrobeLines<int>;

TEST(StrobePairing, EveryFrameGetsItsPulseWhenThePulsesComeLongAfterTheFrames) {
  // The reader was starved: frames 0..9 reached the writer, and only then
  // (500 ms after the last frame, on a loaded machine) their pulses. Deciding
  // on a frame's arrival, or after a wait of any fixed length, gives them none.
  Lines lines(kPeriod, 64);
  std::vector<Lines::Ready> out;
  for (int k = 0; k < 10; ++k) lines.push(k, triggerAt(k), out);
  EXPECT_TRUE(out.empty()) << "no frame is written before its pulse is decided";
  EXPECT_EQ(lines.size(), 10u);
  std::vector<int> all{0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
  lines.add(batchOf(all), out);
  ASSERT_EQ(out.size(), 10u);
  for (int k = 0; k < 10; ++k) {
    EXPECT_EQ(out[k].line, k) << "in order";
    ASSERT_TRUE(out[k].pulse) << k;
    EXPECT_EQ(out[k].pulse->startNs, pulseOf(k).startNs) << k;
    EXPECT_FALSE(out[k].forced);
  }
  EXPECT_EQ(lines.size(), 0u);
}

TEST(StrobePairing, AFrameWhosePulseNeverComesIsWrittenWithoutItOnceALaterPulseSaysSo) {
  Lines lines(kPeriod, 64);
  std::vector<Lines::Ready> out;
  for (int k = 0; k < 5; ++k) lines.push(k, triggerAt(k), out);
  lines.add(batchOf({0, 1}), out);
  ASSERT_EQ(out.size(), 2u);
  // Frame 2's exposure was not seen on the line: until something later is
  // delivered, its pulse may still come.
  out.clear();
  lines.add(StrobeBatch{}, out);
  EXPECT_TRUE(out.empty());
  lines.add(batchOf({3}), out);
  ASSERT_EQ(out.size(), 2u) << "frame 2 without a pulse, frame 3 with its own";
  EXPECT_EQ(out[0].line, 2);
  EXPECT_TRUE(out[0].wantedPulse);
  EXPECT_FALSE(out[0].pulse) << "not the next frame's pulse";
  EXPECT_FALSE(out[0].forced);
  EXPECT_EQ(out[1].line, 3);
  ASSERT_TRUE(out[1].pulse);
  EXPECT_EQ(out[1].pulse->startNs, pulseOf(3).startNs);
  out.clear();
  lines.add(batchOf({4}), out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].line, 4);
  ASSERT_TRUE(out[0].pulse);
  EXPECT_EQ(out[0].pulse->startNs, pulseOf(4).startNs);
}

TEST(StrobePairing, TheReadersWatermarkIsEvidenceWithoutAPulse) {
  Lines lines(kPeriod, 64);
  std::vector<Lines::Ready> out;
  lines.push(0, triggerAt(0), out);
  StrobeBatch b;
  b.completeThroughNs = triggerAt(0) + kPeriod / 4;  // inside the window: not yet
  lines.add(b, out);
  EXPECT_TRUE(out.empty());
  b.completeThroughNs = triggerAt(0) + kPeriod / 2;  // the window's end: none will come
  lines.add(b, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].pulse);
}

TEST(StrobePairing, APulseStartingBeforeItsTriggerWaitsUntilNoNearerOneCanCome) {
  Lines lines(kPeriod, 64);
  std::vector<Lines::Ready> out;
  lines.push(0, triggerAt(0), out);
  StrobeBatch early;
  early.pulses.push_back({triggerAt(0) - 800000, 3 * kMs});  // 0.8 ms early (clock jitter)
  lines.add(early, out);
  EXPECT_TRUE(out.empty()) << "a pulse starting up to 0.8 ms after the trigger would be nearer";
  StrobeBatch nearer;
  nearer.pulses.push_back({triggerAt(0) + 100000, 3 * kMs});
  lines.add(nearer, out);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_TRUE(out[0].pulse);
  EXPECT_EQ(out[0].pulse->startNs, triggerAt(0) + 100000);

  // Alone, the early pulse is the frame's once the watermark passes its mirror image.
  lines.push(1, triggerAt(1), out);
  out.clear();
  StrobeBatch e1;
  e1.pulses.push_back({triggerAt(1) - 300000, 3 * kMs});
  lines.add(e1, out);
  EXPECT_TRUE(out.empty());
  StrobeBatch w;
  w.completeThroughNs = triggerAt(1) + 300000;
  lines.add(w, out);
  ASSERT_EQ(out.size(), 1u);
  ASSERT_TRUE(out[0].pulse);
  EXPECT_EQ(out[0].pulse->startNs, triggerAt(1) - 300000);
}

TEST(StrobePairing, LinesThatNeedNoPulseKeepTheirPlaceBehindAFrameThatWaits) {
  Lines lines(kPeriod, 64);
  std::vector<Lines::Ready> out;
  lines.push(0, triggerAt(0), out);
  lines.push(1, std::nullopt, out);  // e.g. trigger 1 missing
  lines.push(2, triggerAt(2), out);
  EXPECT_TRUE(out.empty());
  lines.add(batchOf({0, 2}), out);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].line, 0);
  EXPECT_TRUE(out[0].pulse);
  EXPECT_EQ(out[1].line, 1);
  EXPECT_FALSE(out[1].wantedPulse);
  EXPECT_FALSE(out[1].pulse);
  EXPECT_EQ(out[2].line, 2);
  ASSERT_TRUE(out[2].pulse);
  EXPECT_EQ(out[2].pulse->startNs, pulseOf(2).startNs);
}

TEST(StrobePairing, TheQueueIsBoundedAndTheEndWritesEveryLineWithThePulsesThatCame) {
  Lines lines(kPeriod, 4);
  std::vector<Lines::Ready> out;
  for (int k = 0; k < 6; ++k) lines.push(k, triggerAt(k), out);
  ASSERT_EQ(out.size(), 2u) << "past 4 lines the oldest go";
  EXPECT_EQ(out[0].line, 0);
  EXPECT_TRUE(out[0].forced);
  EXPECT_FALSE(out[0].pulse);
  EXPECT_EQ(out[1].line, 1);
  EXPECT_EQ(lines.size(), 4u);
  out.clear();
  // Pulse 3 came, 2 and 4 did not (pulse 5 says so for 4), and 5 started 0.2 ms
  // before its trigger: a pulse starting up to 0.2 ms after it would be nearer.
  StrobeBatch b = batchOf({3});
  b.pulses.push_back({triggerAt(5) - 200000, 3 * kMs});
  lines.add(b, out);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].line, 2);
  EXPECT_FALSE(out[0].pulse);
  EXPECT_EQ(out[1].line, 3);
  EXPECT_TRUE(out[1].pulse);
  EXPECT_EQ(out[2].line, 4);
  EXPECT_FALSE(out[2].pulse);
  EXPECT_FALSE(out[2].forced);
  EXPECT_EQ(lines.size(), 1u);
  out.clear();
  // The end: frame 5 with the pulse that came.
  lines.finish(out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].line, 5);
  ASSERT_TRUE(out[0].pulse);
  EXPECT_EQ(out[0].pulse->startNs, triggerAt(5) - 200000);
  EXPECT_FALSE(out[0].forced);
  EXPECT_EQ(lines.size(), 0u);
}

// --- A capture whose strobe reader is starved -------------------------------

constexpr int kFrames = 10;

// Hands every frame over at once when started (the stream thread ran; the
// writer did not yet): each a triggered frame, its camera timestamp the start
// of exposure of trigger k.
class HandCamera final : public CameraBackend {
 public:
  const CameraIdentity& identity() const override { return id_; }
  Expected<ConfigureResult> configure(const CameraRequest&) override { return unsupported("hand camera"); }
  Expected<CameraSettings> settings() override { return unsupported("hand camera"); }
  Status start(FrameSink frames, ErrorSink) override {
    for (int k = 0; k < kFrames; ++k) {
      Frame f;
      f.meta.frameId = static_cast<uint64_t>(k + 1);
      f.meta.cameraTimestampNs = pulseOf(k).startNs;
      f.meta.systemTimestampNs = pulseOf(k).startNs + 5 * kMs;
      f.meta.exposureUs = 3000;
      f.image = cv::Mat(8, 8, CV_8UC1, cv::Scalar(k));
      frames(std::move(f));
    }
    return Status::ok();
  }
  void stop() override {}
  StreamStats stats() const override { return {}; }
  Status softwareTrigger() override { return Status::ok(); }

 private:
  CameraIdentity id_{"Hand-Camera-1", "Hand", "Camera", "1", ""};
};

// The trigger's edges are in at once; its strobe reader is starved: it runs
// only when the writer's loop comes round (stopRequested is its clock), and
// then delivers the pulses of frames at least three behind, in order. A
// pulse that `lost` names never comes.
class StarvedStrobeTrigger final : public TriggerBackend {
 public:
  explicit StarvedStrobeTrigger(std::optional<int> lost = std::nullopt) : lost_(lost) {}
  std::string name() const override { return "starved strobe"; }
  Status start(double, double) override { return Status::ok(); }
  void stop() override {}
  std::vector<TriggerEdge> takeEdges() override {
    std::vector<TriggerEdge> out;
    if (!edgesTaken_)
      for (int k = 0; k < kFrames; ++k) out.push_back({k, triggerAt(k)});
    edgesTaken_ = true;
    return out;
  }
  std::vector<StrobePulse> takeStrobes() override {
    std::vector<StrobePulse> out;
    for (; next_ < released_; ++next_)
      if (next_ != lost_) out.push_back(pulseOf(next_));
    return out;
  }
  bool readsStrobes() const override { return true; }
  bool settleStrobes(int) override { return false; }  // still starved at the end
  int64_t edgesFired() const override { return kFrames; }
  // One round of the writer's loop: the reader runs a little.
  bool round() {
    ++rounds_;
    released_ = std::min(kFrames, std::max(0, rounds_ - 3));
    return released_ >= kFrames && rounds_ > kFrames + 6;  // stop a few rounds after the last pulse
  }
  int released() const { return released_; }

 private:
  std::optional<int> lost_;
  bool edgesTaken_ = false;
  int rounds_ = 0, released_ = 0, next_ = 0;
};

struct Captured {
  std::vector<session::FrameRecord> frames;
  std::vector<int> releasedWhenWritten;  // pulses the reader had delivered when each frame was written
};

Captured captureWith(StarvedStrobeTrigger& trigger) {
  Captured c;
  test::TempDir dir;
  session::SessionInfo info;
  info.source = "hand";
  info.camera.width = 8;
  info.camera.height = 8;
  info.camera.pixelFormat = "Mono8";
  info.camera.bitDepth = 8;
  auto writer = session::SessionWriter::create(dir / "s", info);
  EXPECT_TRUE(writer.hasValue()) << writer.status().message();
  if (!writer) return c;
  std::unique_ptr<CameraBackend> camera = std::make_unique<HandCamera>();
  CaptureOptions o;
  o.triggerRateHz = 30;
  o.stopRequested = [&] { return trigger.round(); };
  o.onFrameWritten = [&](const session::FrameRecord&, const cv::Mat&) { c.releasedWhenWritten.push_back(trigger.released()); };
  auto report = runCapture(camera, &trigger, **writer, o);
  EXPECT_TRUE(report.hasValue()) << report.status().message();
  EXPECT_TRUE((*writer)->close().isOk());
  auto s = session::SessionReader::open(dir / "s");
  EXPECT_TRUE(s.hasValue()) << s.status().message();
  if (s) c.frames = s->frames();
  return c;
}

TEST(StrobePairing, ACaptureWhoseStrobeReaderLagsGivesEveryFrameItsPulse) {
  StarvedStrobeTrigger trigger;
  Captured c = captureWith(trigger);
  ASSERT_EQ(c.frames.size(), static_cast<size_t>(kFrames));
  for (int k = 0; k < kFrames; ++k) {
    const auto& f = c.frames[static_cast<size_t>(k)];
    EXPECT_EQ(f.status, "ok") << k;
    ASSERT_TRUE(f.triggerIndex) << k;
    EXPECT_EQ(*f.triggerIndex, k);
    ASSERT_TRUE(f.extra.contains("strobe")) << "frame " << k << " was written without its pulse";
    EXPECT_EQ(f.extra["strobe"]["start_ns"].get<int64_t>(), pulseOf(k).startNs) << k;
    EXPECT_NEAR(f.extra["strobe"]["exposure_us"].get<double>(), 3000.0, 1e-9) << k;
    EXPECT_FALSE(f.extra.contains("strobe_undecided")) << k;
  }
}

TEST(StrobePairing, ACaptureWritesAFrameWithoutTheStrobeThatNeverCameOnceALaterOneIsIn) {
  StarvedStrobeTrigger trigger(4);
  Captured c = captureWith(trigger);
  ASSERT_EQ(c.frames.size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(c.releasedWhenWritten.size(), static_cast<size_t>(kFrames));
  for (int k = 0; k < kFrames; ++k) {
    const auto& f = c.frames[static_cast<size_t>(k)];
    ASSERT_TRUE(f.triggerIndex) << k;
    EXPECT_EQ(*f.triggerIndex, k);
    if (k == 4) {
      EXPECT_FALSE(f.extra.contains("strobe")) << "frame 4's exposure was not seen on the line";
      // Written on evidence (pulse 5 delivered), not by a clock, nor only at the end.
      EXPECT_GE(c.releasedWhenWritten[4], 6);
      continue;
    }
    ASSERT_TRUE(f.extra.contains("strobe")) << "frame " << k;
    EXPECT_EQ(f.extra["strobe"]["start_ns"].get<int64_t>(), pulseOf(k).startNs) << k;
  }
}

// --- Triggers of frames that come late, while the stream still delivers ----

// Frames handed over one by one when the test says (from the writer's loop):
// a camera working off a backlog, each frame 3 s after its trigger.
class BacklogCamera final : public CameraBackend {
 public:
  const CameraIdentity& identity() const override { return id_; }
  Expected<ConfigureResult> configure(const CameraRequest&) override { return unsupported("backlog camera"); }
  Expected<CameraSettings> settings() override { return unsupported("backlog camera"); }
  Status start(FrameSink frames, ErrorSink) override {
    sink_ = std::move(frames);
    return Status::ok();
  }
  void stop() override {}
  StreamStats stats() const override { return {}; }
  Status softwareTrigger() override { return Status::ok(); }
  void handOver(int64_t triggerNs) {
    Frame f;
    f.meta.frameId = ++id;
    f.meta.cameraTimestampNs = triggerNs + 20000;
    f.meta.systemTimestampNs = realtimeNs();
    f.image = cv::Mat(8, 8, CV_8UC1, cv::Scalar(1));
    sink_(std::move(f));
  }
  uint64_t id = 0;

 private:
  FrameSink sink_;
  CameraIdentity id_{"Backlog-Camera-1", "Backlog", "Camera", "1", ""};
};

class FiredTrigger final : public TriggerBackend {
 public:
  explicit FiredTrigger(std::vector<TriggerEdge> edges) : edges_(std::move(edges)) {}
  std::string name() const override { return "fired"; }
  Status start(double, double) override { return Status::ok(); }
  void stop() override {}
  std::vector<TriggerEdge> takeEdges() override { return std::exchange(edges_, {}); }
  std::vector<StrobePulse> takeStrobes() override { return {}; }
  int64_t edgesFired() const override { return kFrames; }

 private:
  std::vector<TriggerEdge> edges_;
};

TEST(StrobePairing, AFrameArrivingLongAfterItsTriggerKeepsItWhileTheStreamStillDelivers) {
  // Ten triggers fired 3 s ago; their frames come now, one every other round
  // of the writer's loop, which in between finds its queue empty: the old
  // rule (no frame 1 s after the edge: missing) declared them all missing and
  // wrote the frames as untriggered.
  const int64_t t0 = realtimeNs() - 3000 * kMs;
  std::vector<TriggerEdge> edges;
  for (int k = 0; k < kFrames; ++k) edges.push_back({k, t0 + k * kPeriod});
  FiredTrigger trigger(edges);
  test::TempDir dir;
  session::SessionInfo info;
  info.source = "backlog";
  info.camera.width = 8;
  info.camera.height = 8;
  info.camera.pixelFormat = "Mono8";
  info.camera.bitDepth = 8;
  auto writer = session::SessionWriter::create(dir / "s", info);
  ASSERT_TRUE(writer.hasValue()) << writer.status().message();
  auto owned = std::make_unique<BacklogCamera>();
  BacklogCamera* camera = owned.get();
  std::unique_ptr<CameraBackend> backend = std::move(owned);
  CaptureOptions o;
  o.triggerRateHz = 30;
  int round = 0;
  o.stopRequested = [&] {
    ++round;
    const int k = round / 2;
    if (round % 2 == 1 && k < kFrames) camera->handOver(t0 + k * kPeriod);
    return round > 2 * kFrames + 4;
  };
  auto report = runCapture(backend, &trigger, **writer, o);
  ASSERT_TRUE(report.hasValue()) << report.status().message();
  ASSERT_TRUE((*writer)->close().isOk());
  auto s = session::SessionReader::open(dir / "s");
  ASSERT_TRUE(s.hasValue()) << s.status().message();
  ASSERT_EQ(s->frames().size(), static_cast<size_t>(kFrames));
  for (int k = 0; k < kFrames; ++k) {
    const auto& f = s->frames()[static_cast<size_t>(k)];
    EXPECT_EQ(f.status, "ok") << k;
    ASSERT_TRUE(f.triggerIndex) << "frame " << k << " lost its trigger";
    EXPECT_EQ(*f.triggerIndex, k);
    EXPECT_FALSE(f.extra.contains("untriggered")) << k;
  }
}

}  // namespace
}  // namespace blurmatch::acquisition

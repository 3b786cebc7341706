// A capture run: camera (and trigger) into a session folder, with nothing lost
// without a trace.
//
// Threads: the camera's stream thread hands each frame to a bounded queue and
// returns at once (it never waits for the disk); runCapture's thread (the
// caller's) is the writer: it matches frames to trigger edges, writes PNGs and
// frames.jsonl lines through session::SessionWriter, and decides when to stop.
// Every line has the next index: a frame the queue had no room for is a line
// with status "dropped", a trigger that found no frame a line with status
// "missing", a frame that came incomplete a line with its buffer status.
// With a strobe line, a frame waits in the writer (the lines after it behind
// it, in order) until its pulse, or the evidence that none will come, is in:
// pairing depends on timestamps and order alone, not on how long a thread
// waited (acquisition/strobe_matcher.h); at the end every frame waiting is
// written with the pulses that came.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "acquisition/camera.h"
#include "acquisition/trigger.h"
#include "config/status.h"
#include "session/session.h"

namespace blurmatch::acquisition {

struct CaptureProgress {
  int64_t lines = 0;  // frames.jsonl lines written
  int64_t ok = 0;
  int64_t lost = 0;   // lines that are not ok
  int64_t missing = 0, incomplete = 0, dropped = 0;  // the lost ones by kind (the rest: other statuses)
  double silentS = 0; // since the last frame arrived (or the start)
  double elapsedS = 0;
  double fps = 0;     // ok frames per second over the last second
  bool reconnecting = false;
};

struct CaptureOptions {
  int64_t maxFrames = 0;   // stop after this many lines (0: no limit)
  double durationS = 0;    // stop after this long (0: no limit)
  // Trigger pulses (when a trigger is given).
  double triggerRateHz = 30;
  double triggerWidthUs = 100;
  // A trigger with no frame after this long (and at least 10 trigger periods)
  // is missing, where the stream has delivered no frame of any trigger for as
  // long (while it does, a later trigger's frame decides); at the end, the
  // capture waits this long for the frames still in flight, and longer while
  // they still come (10 times at most). acquisition/trigger_matcher.h has the
  // matching rule.
  int64_t maxTriggerLatencyNs = 1000000000;
  size_t queueCapacity = 128;  // frames waiting for the disk
  // With a strobe line: lines held while the front frame's pulse is
  // undecided (acquisition/strobe_matcher.h). Past it the oldest is written
  // with what the line delivered, marked "strobe_undecided".
  size_t strobePendingMax = 64;
  // Polled by the writer loop; true stops the capture cleanly (Ctrl-C).
  std::function<bool()> stopRequested;
  // Called about 4 times a second from the writer loop (a live line on a TTY).
  std::function<void(const CaptureProgress&)> onProgress;
  // The watchdog: called from the writer loop when no frame has come for three
  // periods (the trigger's, else the camera's frame rate, else 1 s; at least
  // 0.3 s), once for each silence, with what it is and what likely causes it.
  std::function<void(const std::string&)> onWarning;
  double cameraFrameRateHz = 0;  // the free-run rate the camera was read back to run at (0: unknown)
  // Called from the writer loop after each frame with an image is on disk (its
  // line written), for a live view. It must return at once (hand the frame to
  // another thread and let that thread skip what it cannot keep up with): the
  // writer waits for it. `image` stays valid after the call (cv::Mat shares it).
  std::function<void(const session::FrameRecord&, const cv::Mat& image)> onFrameWritten;
  // With it, a lost camera is reopened (and reconfigured) by calling this every
  // 0.5 s until it succeeds or the capture ends; triggers fired meanwhile are
  // missing. Without it, a lost camera ends the capture.
  std::function<Expected<std::unique_ptr<CameraBackend>>()> reopen;
};

struct LatencyStats {
  int64_t count = 0;
  double meanUs = 0, stddevUs = 0, minUs = 0, maxUs = 0;
};

// The camera's clock against the host's over a session:
// host = offset + rate (camera - camera0), fitted by least squares over every
// frame with both timestamps. The host's time is the frame's arrival, so the
// residual is the transfer's jitter plus any clock wander; drift_ppm is the
// camera clock's rate error against the host's.
struct ClockMapping {
  int64_t frames = 0;
  int64_t camera0Ns = 0;     // the first frame's camera timestamp (the fit's origin)
  int64_t host0Ns = 0;       // the first frame's host timestamp
  double offsetNs = 0;       // host time at camera0, from host0 (ns; the fitted line, not the first frame)
  int64_t hostAtCamera0Ns() const { return host0Ns + static_cast<int64_t>(std::llround(offsetNs)); }
  double rate = 1;           // host ns per camera ns
  double residualRmsUs = 0, residualMaxUs = 0;
  double driftPpm() const { return (rate - 1.0) * 1e6; }
};
// Fits the mapping; frames < 2 (or every camera timestamp equal) leaves frames = 0.
ClockMapping fitClockMapping(const std::vector<std::pair<int64_t, int64_t>>& cameraHostNs);

struct CaptureReport {
  int64_t lines = 0, ok = 0, incomplete = 0, missing = 0, dropped = 0, otherStatus = 0;
  int64_t triggersFired = 0, triggersMatched = 0;
  int64_t untriggeredFrames = 0;    // frames no trigger explains (while triggering)
  int64_t discardedAfterStop = 0;   // frames that came after --frames N lines were written
  int64_t reconnects = 0;
  double elapsedS = 0;
  StreamStats stream;               // summed over reconnects
  // Trigger edge -> first packet at the host; and -> the camera's timestamp
  // (start of exposure) where the camera's clock is the host's (fake cameras,
  // PTP-synchronised ones), else count 0.
  LatencyStats triggerToArrival, triggerToCameraTimestamp;
  ClockMapping clock;  // the camera's clock mapped to the host's
  // Chunk data against its frame: ChunkTimestamp equal to the frame's own
  // timestamp (aligned), to the frame before's (lagging by one: a firmware
  // fault; such a frame's chunk values are not used), or neither.
  struct ChunkCheck {
    int64_t frames = 0, aligned = 0, laggingByOne = 0, other = 0;
  } chunks;
  // Strobe pulses (the camera's ExposureActive, where rig.trigger.strobe_line
  // reads it): received, and given to the frame they measured.
  struct StrobeCount {
    int64_t received = 0, matched = 0;
    int64_t undecided = 0;  // frames written before their pulse was decided (strobePendingMax lines waited)
  } strobes;
  bool stoppedByUser = false;
  Status cameraError;  // the camera was lost (and not reopened)
  Status writeError;   // the disk refused a frame (full disk): the capture stopped there
  // The "stream_stats" object session.json gets.
  nlohmann::json toJson() const;
};

// Runs the capture until maxFrames lines, durationS, stopRequested, a lost
// camera (without reopen) or a write error. The session stays valid in every
// case; the report says why it stopped. Errors returned (not in the report)
// are only those that prevent starting: the camera or trigger failing to start.
Expected<CaptureReport> runCapture(std::unique_ptr<CameraBackend>& camera, TriggerBackend* trigger,
                                   session::SessionWriter& writer, const CaptureOptions& options);

}  // namespace blurmatch::acquisition

#include "acquisition/capture.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "acquisition/strobe_matcher.h"
#include "acquisition/trigger_matcher.h"
#include "config/failpoint.h"
#include "config/log.h"

namespace blurmatch::acquisition {
namespace {

using Clock = std::chrono::steady_clock;

// Frames from the stream thread to the writer; never blocks the producer.
class FrameQueue {
 public:
  explicit FrameQueue(size_t capacity) : capacity_(capacity) {}
  void push(Frame&& f) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (items_.size() >= capacity_) {
      // No room: keep the metadata so the frame still gets its line.
      f.image.release();
      f.meta.bufferStatus = BufferStatus::kError;
      dropped_.push_back(f.meta);
    } else {
      items_.push_back(std::move(f));
    }
    cv_.notify_one();
  }
  // Waits up to `timeout` for a frame or a dropped frame's metadata.
  bool pop(Frame& out, bool& wasDropped, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [this] { return !items_.empty() || !dropped_.empty(); });
    // Keep arrival order between kept and dropped frames by system timestamp.
    bool haveItem = !items_.empty(), haveDrop = !dropped_.empty();
    if (!haveItem && !haveDrop) return false;
    if (haveDrop && (!haveItem || dropped_.front().systemTimestampNs < items_.front().meta.systemTimestampNs)) {
      out = Frame{dropped_.front(), {}};
      dropped_.pop_front();
      wasDropped = true;
      return true;
    }
    out = std::move(items_.front());
    items_.pop_front();
    wasDropped = false;
    return true;
  }

 private:
  size_t capacity_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Frame> items_;
  std::deque<FrameMeta> dropped_;
};

struct LatencyAccumulator {
  int64_t n = 0;
  double sum = 0, sumSq = 0, lo = 0, hi = 0;
  void add(double us) {
    if (n == 0) lo = hi = us;
    lo = std::min(lo, us);
    hi = std::max(hi, us);
    ++n;
    sum += us;
    sumSq += us * us;
  }
  LatencyStats stats() const {
    LatencyStats s;
    s.count = n;
    if (n == 0) return s;
    s.meanUs = sum / n;
    s.stddevUs = std::sqrt(std::max(0.0, sumSq / n - s.meanUs * s.meanUs));
    s.minUs = lo;
    s.maxUs = hi;
    return s;
  }
};

StreamStats add(StreamStats a, const StreamStats& b) {
  a.completed += b.completed;
  a.failures += b.failures;
  a.underruns += b.underruns;
  a.timeouts += b.timeouts;
  a.missingFrames += b.missingFrames;
  a.missingPackets += b.missingPackets;
  a.resendRequests += b.resendRequests;
  a.resentPackets += b.resentPackets;
  a.receivedPackets += b.receivedPackets;
  a.transferredBytes += b.transferredBytes;
  return a;
}

nlohmann::json latencyJson(const LatencyStats& s) {
  return {{"count", s.count}, {"mean_us", s.meanUs}, {"stddev_us", s.stddevUs}, {"min_us", s.minUs}, {"max_us", s.maxUs}};
}

// A trigger with no frame is missing after maxTriggerLatencyNs, and never
// sooner than 10 trigger periods.
TriggerMatcher::Options matcherOptions(const CaptureOptions& o) {
  TriggerMatcher::Options m;
  m.periodNs = o.triggerRateHz > 0 ? static_cast<int64_t>(1e9 / o.triggerRateHz) : 1000000000;
  m.missingAfterNs = std::max<int64_t>(o.maxTriggerLatencyNs, 10 * m.periodNs);
  return m;
}

class Runner {
 public:
  Runner(std::unique_ptr<CameraBackend>& camera, TriggerBackend* trigger, session::SessionWriter& writer,
         const CaptureOptions& options)
      : camera_(camera), trigger_(trigger), writer_(writer), options_(options), queue_(options.queueCapacity),
        matcher_(matcherOptions(options)),
        pending_(matcherOptions(options).periodNs, options.strobePendingMax),
        readsStrobes_(trigger && trigger->readsStrobes()) {}

  Expected<CaptureReport> run();

 private:
  Status startCamera();
  bool limitReached() const { return options_.maxFrames > 0 && report_.lines >= options_.maxFrames; }
  // The lines written and those waiting for their strobe pulse make the frame
  // count: no more frames are taken from the queue.
  bool linesInHand() const {
    return options_.maxFrames > 0 && report_.lines + static_cast<int64_t>(pending_.size()) >= options_.maxFrames;
  }
  // Writes one line (and its image); false once the capture must stop.
  bool writeLine(session::FrameRecord record, const cv::Mat* image);
  bool writeMissing(const std::vector<TriggerEdge>& edges, const char* status);
  bool handleFrame(Frame& frame, bool dropped);

  // Every line goes through the pending queue, in order: a triggered frame
  // waits there while its strobe pulse is undecided (acquisition/strobe_matcher.h:
  // decided by the pulses' timestamps and the order the reader delivers
  // them, never by how long anyone waited), the lines after it behind it.
  struct PendingLine {
    session::FrameRecord record;
    cv::Mat image;
    bool hasImage = false;
    bool isFrame = false;  // a frame (not a missing trigger or gap)
  };
  using Pending = PendingStrobeLines<PendingLine>;
  // Queues a line; `strobeTriggerNs`: it waits for the pulse of that trigger's frame.
  bool emit(PendingLine line, std::optional<int64_t> strobeTriggerNs) {
    std::vector<Pending::Ready> ready;
    pending_.push(std::move(line), readsStrobes_ ? strobeTriggerNs : std::nullopt, ready);
    return writeReady(ready);
  }
  bool writeReady(std::vector<Pending::Ready>& ready);
  // Takes the trigger's new edges and strobe pulses (and writes the lines the
  // pulses decide); false once the capture must stop.
  bool pullTriggers() {
    if (!trigger_) return true;
    matcher_.add(trigger_->takeEdges());
    StrobeBatch batch = trigger_->takeStrobeBatch();
    report_.strobes.received += static_cast<int64_t>(batch.pulses.size());
    std::vector<Pending::Ready> ready;
    pending_.add(batch, ready);
    return writeReady(ready);
  }
  // The end: the strobe reader catches up with its line, then every line
  // still waiting is written, with the pulses that came.
  bool finishPending(bool canWrite);
  // Free run: the frames the camera numbered but that have not arrived. A
  // frame that lost packets can arrive after later ones (Aravis holds it for
  // the resends), so a skipped id stays awaited until the stream has delivered
  // a frame kLateFrameWindow ids ahead of it (Aravis discards a frame that far
  // behind the newest: it cannot come any more), a new camera numbers afresh,
  // or the capture ends; only then is it a `missing` line. A late frame fills
  // its gap instead. Order decides, never how long a thread waited.
  // Returns the frame's id: the reported one, or for a failed buffer whose
  // reported id is stale (a reused buffer whose leader packet was lost keeps
  // the id and timestamp of its previous frame; a fresh one has 0) the oldest
  // id still waiting, else the one after the newest: the frame it most likely
  // was (the line keeps the reported id as frame_id_reported).
  uint64_t noteFreeRunFrameId(uint64_t id, bool complete);
  bool flushGaps(bool all);
  void progress(bool force);

  std::unique_ptr<CameraBackend>& camera_;
  TriggerBackend* trigger_;
  session::SessionWriter& writer_;
  const CaptureOptions& options_;
  FrameQueue queue_;
  TriggerMatcher matcher_;
  CaptureReport report_;
  std::mutex errorMutex_;
  std::optional<Status> cameraLost_;
  StreamStats previousStats_;
  std::optional<uint64_t> lastFrameId_;  // the highest frame id seen (wrap-aware)
  std::deque<uint64_t> pendingGaps_;  // awaited frame ids, oldest first
  Clock::time_point start_;
  Clock::time_point lastProgress_;
  std::deque<std::pair<Clock::time_point, int64_t>> okHistory_;
  Clock::time_point lastFrameAt_;
  bool silenceWarned_ = false;
  void watchdog();
  LatencyAccumulator toArrival_, toCamera_;
  std::vector<std::pair<int64_t, int64_t>> clockPairs_;  // (camera, host) of every ok frame
  int64_t previousCameraTimestampNs_ = 0;               // of the last complete frame
  Pending pending_;                                      // lines waiting for a strobe pulse, and those behind them
  bool readsStrobes_ = false;                            // the trigger reads a strobe line
  // The arrival of the newest frame that answered a trigger (or the start):
  // while the stream delivers such frames, a trigger still without one is
  // resolved by their order (the camera answers in order: a later trigger's
  // frame makes it missing), not by time. Only once the stream has been
  // silent for missingAfterNs are triggers that old declared missing by time.
  int64_t streamAliveNs_ = 0;
  // The triggers no frame answered for missingAfterNs, where the stream has
  // been silent that long, judged at `quietSinceNs` (an instant at which the
  // writer found its queue empty: every frame handed over before it is handled).
  std::vector<TriggerEdge> expireSilent(int64_t quietSinceNs) {
    if (quietSinceNs - streamAliveNs_ < matcherOptions(options_).missingAfterNs) return {};
    return matcher_.expire(quietSinceNs);
  }
  bool strobeForcedWarned_ = false;
  bool reconnecting_ = false;
  bool callbackFailed_ = false;  // onFrameWritten threw once (reported once)
};

Status Runner::startCamera() {
  lastFrameId_.reset();
  return camera_->start([this](Frame&& f) { queue_.push(std::move(f)); },
                        [this](const Status& s) {
                          std::lock_guard<std::mutex> lock(errorMutex_);
                          if (!cameraLost_) cameraLost_ = s;
                        });
}

bool Runner::writeLine(session::FrameRecord record, const cv::Mat* image) {
  if (limitReached()) return false;
  record.index = report_.lines;
  Status s = writer_.writeFrame(record, image);
  if (!s) {
    report_.writeError = s.withContext("frame " + std::to_string(record.index) + " not written; the session holds frames 0.." +
                                       std::to_string(record.index - 1));
    BM_LOG(Acquisition, Error) << report_.writeError.message();
    return false;
  }
  ++report_.lines;
  if (image && options_.onFrameWritten) {
    // The frame is recorded; what the caller does with it (the live view's copy)
    // is not the capture's: its failure is reported once and the capture goes on.
    try {
      failpoint("capture.frame_callback");
      options_.onFrameWritten(record, *image);
    } catch (...) {
      if (!callbackFailed_) {
        callbackFailed_ = true;
        const std::string m = statusFromCurrentException("frame " + std::to_string(record.index) +
                                                         " was recorded, but the live view did not get it")
                                  .message() +
                              " (the capture goes on; later failures are not reported)";
        if (options_.onWarning) options_.onWarning(m);
        else BM_LOG(Acquisition, Warn) << m;
      }
    }
  }
  if (record.status == "ok") {
    ++report_.ok;
    okHistory_.emplace_back(Clock::now(), report_.ok);
  } else if (record.status == "incomplete") {
    ++report_.incomplete;
  } else if (record.status == "missing") {
    ++report_.missing;
  } else if (record.status == "dropped") {
    ++report_.dropped;
  } else {
    ++report_.otherStatus;
  }
  return !limitReached();
}

bool Runner::writeMissing(const std::vector<TriggerEdge>& edges, const char* status) {
  for (const auto& e : edges) {
    session::FrameRecord r;
    r.status = status;
    r.triggerIndex = e.index;
    r.extra["trigger_timestamp_ns"] = e.timestampNs;
    if (!emit({std::move(r), {}, false, false}, std::nullopt)) return false;
  }
  return true;
}

bool Runner::writeReady(std::vector<Pending::Ready>& ready) {
  for (size_t i = 0; i < ready.size(); ++i) {
    Pending::Ready& r = ready[i];
    if (r.pulse) {
      ++report_.strobes.matched;
      r.line.record.extra["strobe"] = {{"start_ns", r.pulse->startNs},
                                       {"end_ns", r.pulse->startNs + r.pulse->lengthNs},
                                       {"exposure_us", r.pulse->lengthNs / 1e3}};
    }
    if (r.forced) {
      // Written before the evidence came: the strobe line fell far behind.
      ++report_.strobes.undecided;
      r.line.record.extra["strobe_undecided"] = true;
      if (!strobeForcedWarned_) {
        strobeForcedWarned_ = true;
        const std::string m = "the strobe line said nothing about frame " + std::to_string(report_.lines) + " while " +
                              std::to_string(options_.strobePendingMax) +
                              " more lines waited: frames are written without waiting for their pulse until it "
                              "catches up (is the line wired to the camera's ExposureActive output?)";
        if (options_.onWarning) options_.onWarning(m);
        else BM_LOG(Acquisition, Warn) << m;
      }
    }
    const int64_t before = report_.lines;
    if (!writeLine(r.line.record, r.line.hasImage ? &r.line.image : nullptr)) {
      for (size_t j = report_.lines > before ? i + 1 : i; j < ready.size(); ++j)
        if (ready[j].line.isFrame) ++report_.discardedAfterStop;
      return false;
    }
  }
  return true;
}

bool Runner::finishPending(bool canWrite) {
  if (pending_.size() == 0) return canWrite;
  // The reader may not have run since the last frames' pulses reached the
  // host: it reads what its line holds before they are written.
  if (readsStrobes_ && !trigger_->settleStrobes(2000)) {
    BM_LOG(Acquisition, Warn) << "the strobe reader did not catch up with its line within 2 s; the last frames are "
                                 "written with the pulses it had delivered";
  }
  std::vector<Pending::Ready> ready;
  if (trigger_) {
    StrobeBatch batch = trigger_->takeStrobeBatch();
    report_.strobes.received += static_cast<int64_t>(batch.pulses.size());
    pending_.add(batch, ready);
  }
  pending_.finish(ready);
  if (canWrite) return writeReady(ready);
  for (const auto& r : ready)
    if (r.line.isFrame) ++report_.discardedAfterStop;
  return false;
}

// GigE Vision block ids are 16 bits, wrap and skip 0; extended (64-bit) ids do not wrap.
// How far `id` is ahead of `last`: 1 for the next frame, 0 for the same, and
// negative for an older one.
int64_t frameIdAhead(uint64_t last, uint64_t id) {
  if (last > 65535 || id > 65535) return static_cast<int64_t>(id) - static_cast<int64_t>(last);
  const int64_t d = (static_cast<int64_t>(id) - static_cast<int64_t>(last) + 65535) % 65535;
  return d < 32768 ? d : d - 65535;
}

uint64_t nextFrameId(uint64_t id) { return id == 65535 ? 1 : id + 1; }

// Aravis' ARV_GV_STREAM_DISCARD_LATE_FRAME_THRESHOLD: a frame this many ids
// behind the newest is dropped by the stream, so an id this far behind is not
// awaited any more.
constexpr int64_t kLateFrameWindow = 100;

uint64_t Runner::noteFreeRunFrameId(uint64_t id, bool complete) {
  for (auto it = pendingGaps_.begin(); it != pendingGaps_.end(); ++it) {
    if (*it == id && id != 0) {  // a late frame: it fills its own gap
      pendingGaps_.erase(it);
      return id;
    }
  }
  const int64_t ahead = lastFrameId_ && id != 0 ? frameIdAhead(*lastFrameId_, id) : 1;
  if (id == 0 || ahead <= 0) {
    // Not ahead of the newest frame and not awaited: a repeated or stale id.
    if (!complete && !pendingGaps_.empty()) {
      const uint64_t filled = pendingGaps_.front();
      pendingGaps_.pop_front();
      return filled;
    }
    if (!complete && lastFrameId_) {  // in order: the frame after the newest
      lastFrameId_ = nextFrameId(*lastFrameId_);
      return *lastFrameId_;
    }
    return id;
  }
  if (lastFrameId_ && ahead < 1000)
    for (uint64_t g = nextFrameId(*lastFrameId_); g != id; g = nextFrameId(g)) pendingGaps_.push_back(g);
  lastFrameId_ = id;
  return id;
}

bool Runner::flushGaps(bool all) {
  while (!pendingGaps_.empty() &&
         (all || !lastFrameId_ || frameIdAhead(pendingGaps_.front(), *lastFrameId_) >= kLateFrameWindow)) {
    session::FrameRecord gap;
    gap.status = "missing";
    gap.extra["frame_id"] = pendingGaps_.front();
    pendingGaps_.pop_front();
    if (!emit({std::move(gap), {}, false, false}, std::nullopt)) return false;
  }
  return true;
}

bool Runner::handleFrame(Frame& frame, bool dropped) {
  const FrameMeta& m = frame.meta;
  session::FrameRecord r;
  r.timestampNs = m.cameraTimestampNs;
  r.exposureUs = m.exposureUs;
  r.gainDb = m.gainDb;
  r.status = dropped ? "dropped" : bufferStatusWord(m.bufferStatus);
  r.extra["frame_id"] = m.frameId;
  r.extra["system_timestamp_ns"] = m.systemTimestampNs;
  if (!dropped && m.bufferStatus == BufferStatus::kOk && m.cameraTimestampNs > 0 && m.systemTimestampNs > 0)
    clockPairs_.emplace_back(m.cameraTimestampNs, m.systemTimestampNs);
  // The camera's chunks, and whether they belong to this frame: a chunk whose
  // timestamp is the frame before's lags by one (a known firmware fault), and
  // its exposure would be fitted as an exposure offset; the read-back value is
  // used instead, and the session says so.
  bool chunkLags = false, chunkAligned = false;
  if (m.chunk) {
    nlohmann::ordered_json c = nlohmann::ordered_json::object();
    if (m.chunk->exposureUs) c["exposure_us"] = *m.chunk->exposureUs;
    if (m.chunk->timestampNs) c["timestamp_ns"] = *m.chunk->timestampNs;
    if (m.chunk->frameId) c["frame_id"] = *m.chunk->frameId;
    if (m.chunk->gainDb) c["gain_db"] = *m.chunk->gainDb;
    r.extra["chunk"] = c;
    if (m.chunk->timestampNs && m.cameraTimestampNs > 0) {
      ++report_.chunks.frames;
      if (*m.chunk->timestampNs == m.cameraTimestampNs) {
        ++report_.chunks.aligned;
        chunkAligned = true;
      } else if (previousCameraTimestampNs_ > 0 && *m.chunk->timestampNs == previousCameraTimestampNs_) {
        ++report_.chunks.laggingByOne;
        chunkLags = true;
        r.extra["chunk_lags_frame"] = true;
      } else {
        ++report_.chunks.other;
      }
    }
  }
  if (m.bufferStatus == BufferStatus::kOk && m.cameraTimestampNs > 0) previousCameraTimestampNs_ = m.cameraTimestampNs;
  if (chunkLags || !m.exposureFromChunk) r.exposureUs = m.exposureReadBackUs ? m.exposureReadBackUs : m.exposureUs;
  if (r.exposureUs) r.extra["exposure_source"] = m.exposureFromChunk && !chunkLags ? "chunk" : "read_back";
  if (r.timestampNs && *r.timestampNs > 0)
    r.extra["timestamp_source"] = chunkAligned ? "chunk" : "stream";
  std::optional<int64_t> strobeTriggerNs;
  if (trigger_) {
    if (!pullTriggers()) return false;
    // Matched on the start of exposure (the camera's timestamp), not on arrival.
    auto match = matcher_.match(m.cameraTimestampNs, m.systemTimestampNs);
    if (!writeMissing(match.missing, "missing")) return false;
    if (match.trigger) {
      ++report_.triggersMatched;
      streamAliveNs_ = std::max(streamAliveNs_, m.systemTimestampNs);
      r.triggerIndex = match.trigger->index;
      r.extra["trigger_timestamp_ns"] = match.trigger->timestampNs;
      r.extra["matched_by"] = match.byCameraClock ? "camera_timestamp" : "arrival";
      // The exposure as the camera's strobe line measured it, once decided.
      strobeTriggerNs = match.trigger->timestampNs;
      toArrival_.add((m.systemTimestampNs - match.trigger->timestampNs) / 1e3);
      if (match.byCameraClock && matcher_.clockModel() == TriggerMatcher::ClockModel::kHost)
        toCamera_.add((m.cameraTimestampNs - match.trigger->timestampNs) / 1e3);
    } else {
      ++report_.untriggeredFrames;
      r.extra["untriggered"] = true;
    }
  } else {
    const uint64_t id = noteFreeRunFrameId(m.frameId, r.status == "ok");
    if (id != m.frameId) {
      r.extra["frame_id"] = id;
      r.extra["frame_id_reported"] = m.frameId;
    }
  }
  const bool ok = r.status == "ok" && !frame.image.empty();
  PendingLine line{std::move(r), {}, ok, true};
  if (ok) line.image = std::move(frame.image);
  return emit(std::move(line), strobeTriggerNs);
}

void Runner::progress(bool force) {
  auto now = Clock::now();
  if (!options_.onProgress || (!force && now - lastProgress_ < std::chrono::milliseconds(250))) return;
  lastProgress_ = now;
  while (!okHistory_.empty() && now - okHistory_.front().first > std::chrono::seconds(1)) okHistory_.pop_front();
  CaptureProgress p;
  p.lines = report_.lines;
  p.ok = report_.ok;
  p.lost = report_.lines - report_.ok;
  p.elapsedS = std::chrono::duration<double>(now - start_).count();
  p.fps = okHistory_.empty() ? 0.0 : static_cast<double>(okHistory_.size()) / std::min(1.0, std::max(1e-3, p.elapsedS));
  p.reconnecting = reconnecting_;
  p.missing = report_.missing;
  p.incomplete = report_.incomplete;
  p.dropped = report_.dropped;
  p.silentS = std::chrono::duration<double>(now - lastFrameAt_).count();
  options_.onProgress(p);
}

void Runner::watchdog() {
  if (!options_.onWarning || reconnecting_) return;
  const double periodS = trigger_ && options_.triggerRateHz > 0 ? 1.0 / options_.triggerRateHz
                         : options_.cameraFrameRateHz > 0     ? 1.0 / options_.cameraFrameRateHz
                                                              : 1.0;
  const double limitS = std::max(0.3, 3.0 * periodS);
  const double silentS = std::chrono::duration<double>(Clock::now() - lastFrameAt_).count();
  if (silentS < limitS || silenceWarned_) return;
  silenceWarned_ = true;
  char head[96];
  std::snprintf(head, sizeof(head), "no frame for %.1f s (three periods are %.2f s): ", silentS, 3.0 * periodS);
  std::string cause = trigger_ ? "triggers are fired but no frame answers them: is the trigger line wired to the "
                                 "camera's trigger input, and is the camera's TriggerSource that line? (a simulated "
                                 "trigger fires only blurmatch's simulated camera)"
                               : "the camera sends nothing: is it waiting for a trigger (TriggerMode On), or do its "
                                 "packets not reach this host (socket buffers and MTU: blurmatch doctor; a firewall; "
                                 "another host holding the control channel)?";
  options_.onWarning(head + cause);
}

Expected<CaptureReport> Runner::run() {
  BM_RETURN_IF_ERROR(startCamera());
  start_ = lastProgress_ = lastFrameAt_ = Clock::now();
  if (trigger_) {
    streamAliveNs_ = realtimeNs();
    Status s = trigger_->start(options_.triggerRateHz, options_.triggerWidthUs);
    if (!s) {
      camera_->stop();
      return s;
    }
  }
  auto elapsed = [this] { return std::chrono::duration<double>(Clock::now() - start_).count(); };
  bool stop = false;
  Clock::time_point nextReopen{};
  while (!stop) {
    if (options_.stopRequested && options_.stopRequested()) {
      report_.stoppedByUser = true;
      break;
    }
    if (options_.durationS > 0 && elapsed() >= options_.durationS) break;
    // Every line still to write is in hand (some may wait for their strobe
    // pulse): the capture's end, where they are written (finishPending).
    if (linesInHand()) break;
    Frame frame;
    bool dropped = false;
    // Taken before looking at the queue: when it is found empty, every frame
    // the stream handed over before this instant has been handled, however
    // late this thread runs; a trigger older than that by missingAfterNs is
    // missing for the stream's delay, not this thread's.
    const int64_t quietSinceNs = realtimeNs();
    if (queue_.pop(frame, dropped, std::chrono::milliseconds(pending_.size() ? 2 : 20))) {
      lastFrameAt_ = Clock::now();
      silenceWarned_ = false;
      if (!handleFrame(frame, dropped) || !flushGaps(false)) break;
      progress(false);
      continue;
    }
    if (!flushGaps(false)) break;
    watchdog();
    // Quiet: triggers with no frame for too long are missing.
    if (!pullTriggers()) break;
    if (!writeMissing(expireSilent(quietSinceNs), "missing")) break;
    std::optional<Status> lost;
    {
      std::lock_guard<std::mutex> lock(errorMutex_);
      lost = cameraLost_;
    }
    if (lost && !reconnecting_) {
      camera_->stop();
      previousStats_ = add(previousStats_, camera_->stats());
      if (!flushGaps(true)) break;  // those frames will not come: a new camera numbers afresh
      if (!options_.reopen) {
        report_.cameraError = *lost;
        stop = true;
        break;
      }
      BM_LOG(Acquisition, Warn) << lost->message() << "; reconnecting";
      reconnecting_ = true;
      camera_.reset();
      nextReopen = Clock::now();
    }
    if (reconnecting_ && Clock::now() >= nextReopen) {
      auto cam = options_.reopen();
      if (cam) {
        camera_ = std::move(*cam);
        {
          std::lock_guard<std::mutex> lock(errorMutex_);
          cameraLost_.reset();
        }
        Status s = startCamera();
        if (s) {
          matcher_.resetClock();  // the camera may have restarted its clock
          streamAliveNs_ = std::max(streamAliveNs_, realtimeNs());
          reconnecting_ = false;
          ++report_.reconnects;
          BM_LOG(Acquisition, Warn) << "camera " << camera_->identity().deviceId << " is back; capture resumed";
        } else {
          BM_LOG(Acquisition, Info) << "restart failed: " << s.message();
          camera_.reset();
        }
      }
      nextReopen = Clock::now() + std::chrono::milliseconds(500);
    }
    progress(false);
  }
  // Stop: no new triggers. Drain: the frames of the last triggers are still
  // on their way (a loaded machine delays them by much more than a period);
  // wait for them until every trigger is resolved, each trigger waiting at
  // most its own missingAfterNs, before the rest are declared missing.
  if (trigger_) trigger_->stop();
  bool canWrite = report_.writeError.isOk() && !limitReached();
  if (canWrite) canWrite = pullTriggers();
  // Each trigger waits missingAfterNs at least, and longer while the stream
  // still delivers frames of earlier triggers (a camera working off its
  // backlog), 10 times that at most.
  const int64_t missingAfterNs = matcherOptions(options_).missingAfterNs;
  const auto drainStart = Clock::now();
  auto draining = [&] {
    const auto waited = Clock::now() - drainStart;
    if (waited >= std::chrono::nanoseconds(10 * missingAfterNs)) return false;
    return waited < std::chrono::nanoseconds(missingAfterNs) || realtimeNs() - streamAliveNs_ < missingAfterNs;
  };
  if (camera_ && !reconnecting_ && report_.cameraError.isOk()) {
    while (canWrite && trigger_ && matcher_.pending() > 0 && !linesInHand() && draining()) {
      Frame frame;
      bool dropped = false;
      const int64_t quietSinceNs = realtimeNs();  // as in the loop above
      if (queue_.pop(frame, dropped, std::chrono::milliseconds(10))) {
        canWrite = handleFrame(frame, dropped);
        continue;
      }
      {
        std::lock_guard<std::mutex> lock(errorMutex_);
        if (cameraLost_) break;  // nothing more will come
      }
      canWrite = pullTriggers() && writeMissing(expireSilent(quietSinceNs), "missing");
    }
    camera_->stop();
  }
  // What is still queued arrived before the camera stopped: record it.
  Frame frame;
  bool dropped = false;
  while (queue_.pop(frame, dropped, std::chrono::milliseconds(0))) {
    if (canWrite && !linesInHand()) canWrite = handleFrame(frame, dropped);
    else ++report_.discardedAfterStop;
  }
  if (canWrite) canWrite = pullTriggers();
  if (canWrite && !linesInHand()) canWrite = writeMissing(matcher_.takeAll(), "missing");
  canWrite = finishPending(canWrite);
  if (canWrite) canWrite = flushGaps(true);
  report_.stream = camera_ ? add(previousStats_, camera_->stats()) : previousStats_;
  report_.triggersFired = trigger_ ? trigger_->edgesFired() : 0;
  report_.triggerToArrival = toArrival_.stats();
  report_.triggerToCameraTimestamp = toCamera_.stats();
  report_.clock = fitClockMapping(clockPairs_);
  report_.elapsedS = elapsed();
  progress(true);
  return report_;
}

}  // namespace

ClockMapping fitClockMapping(const std::vector<std::pair<int64_t, int64_t>>& pairs) {
  ClockMapping m;
  if (pairs.size() < 2) return m;
  // Centred sums in double (nanoseconds since the first frame: exact to well
  // under a nanosecond over days).
  const int64_t c0 = pairs.front().first, h0 = pairs.front().second;
  double sx = 0, sy = 0;
  for (const auto& [c, h] : pairs) sx += static_cast<double>(c - c0), sy += static_cast<double>(h - h0);
  const double n = static_cast<double>(pairs.size()), mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (const auto& [c, h] : pairs) {
    const double x = static_cast<double>(c - c0) - mx, y = static_cast<double>(h - h0) - my;
    sxx += x * x, sxy += x * y;
  }
  if (!(sxx > 0)) return m;
  m.rate = sxy / sxx;
  m.camera0Ns = c0;
  m.host0Ns = h0;
  m.offsetNs = my - m.rate * mx;
  double ss = 0, worst = 0;
  for (const auto& [c, h] : pairs) {
    const double predicted = m.offsetNs + m.rate * static_cast<double>(c - c0);
    const double r = static_cast<double>(h - h0) - predicted;
    ss += r * r, worst = std::max(worst, std::abs(r));
  }
  m.frames = static_cast<int64_t>(pairs.size());
  m.residualRmsUs = std::sqrt(ss / n) / 1e3;
  m.residualMaxUs = worst / 1e3;
  return m;
}

nlohmann::json CaptureReport::toJson() const {
  nlohmann::json j;
  j["completed"] = stream.completed;
  j["failures"] = stream.failures;
  j["underruns"] = stream.underruns;
  j["timeouts"] = stream.timeouts;
  j["missing_frames"] = stream.missingFrames;
  j["missing_packets"] = stream.missingPackets;
  j["resend_requests"] = stream.resendRequests;
  j["resent_packets"] = stream.resentPackets;
  j["received_packets"] = stream.receivedPackets;
  j["transferred_bytes"] = stream.transferredBytes;
  j["lines"] = {{"total", lines}, {"ok", ok}, {"incomplete", incomplete}, {"missing", missing},
                {"dropped", dropped}, {"other", otherStatus}};
  j["triggers"] = {{"fired", triggersFired}, {"matched", triggersMatched}, {"untriggered_frames", untriggeredFrames}};
  j["strobes"] = {{"received", strobes.received}, {"matched", strobes.matched}, {"undecided", strobes.undecided}};
  j["chunks"] = {{"frames", chunks.frames},
                 {"aligned", chunks.aligned},
                 {"lagging_by_one", chunks.laggingByOne},
                 {"other", chunks.other}};
  j["latency"] = {{"trigger_to_arrival", latencyJson(triggerToArrival)},
                  {"trigger_to_camera_timestamp", latencyJson(triggerToCameraTimestamp)}};
  if (clock.frames > 0)
    j["clock_mapping"] = {{"frames", clock.frames},
                          {"camera0_ns", clock.camera0Ns},
                          {"host_at_camera0_ns", clock.hostAtCamera0Ns()},
                          {"host_ns_per_camera_ns", clock.rate},
                          {"drift_ppm", clock.driftPpm()},
                          {"residual_rms_us", clock.residualRmsUs},
                          {"residual_max_us", clock.residualMaxUs}};
  else
    j["clock_mapping"] = nullptr;
  j["discarded_after_stop"] = discardedAfterStop;
  j["reconnects"] = reconnects;
  j["elapsed_s"] = elapsedS;
  j["stopped_by"] = !writeError.isOk() ? "write_error" : !cameraError.isOk() ? "camera_lost" : stoppedByUser ? "user" : "limit";
  if (!cameraError.isOk()) j["camera_error"] = cameraError.message();
  if (!writeError.isOk()) j["write_error"] = writeError.message();
  return j;
}

Expected<CaptureReport> runCapture(std::unique_ptr<CameraBackend>& camera, TriggerBackend* trigger,
                                   session::SessionWriter& writer, const CaptureOptions& options) {
  if (!camera) return internalError("runCapture without a camera");
  Runner runner(camera, trigger, writer, options);
  return runner.run();
}

}  // namespace blurmatch::acquisition

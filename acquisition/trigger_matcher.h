// Matches trigger edges to the frames they caused. Pure logic (no threads, no
// devices), so that it is tested on its own.
//
// A frame is matched by its START OF EXPOSURE, the camera's timestamp, not by
// when it reached the host: arrival is late by an amount that grows without
// bound on a loaded machine (frames then arrive after later triggers), while
// the camera latches its timestamp when the exposure starts. The camera's
// timestamp is mapped to host time by a clock model, chosen on the first frame
// that has one:
//   kHost    the camera's clock is the host's (|arrival - camera| < 1 s: PTP
//            cameras synchronised with the host, Aravis' fake cameras, ours):
//            the exposure started at the camera's timestamp.
//   kOffset  any other clock: host = camera + offset. The offset is taken from
//            the first frame, paired with the earliest pending trigger (in
//            triggered mode the camera makes no frame before the first edge),
//            then from every matched frame (it follows clock drift), and never
//            so large that the exposure would start after the frame arrived.
// The frame then belongs to the pending trigger nearest its exposure start,
// at most half a trigger period before it (the trigger-to-exposure delay of a
// camera is microseconds) and, on the host's clock, at most 1 ms after it. A frame without a camera timestamp falls back to arrival:
// the latest pending trigger fired at or before it (load-sensitive).
//
// Missing: a trigger is declared missing only when a frame of a LATER trigger
// has been matched (frames arrive in the order they were exposed), or when it
// has had no frame for missingAfterNs (expire: the capture asks only once the
// stream has been silent that long, judged at an instant its queue was found
// empty, so that neither a late writer nor a camera working off a backlog
// loses a frame's trigger), or at the end (takeAll, after the caller drained
// the frames in flight). A frame that no pending trigger
// explains is not matched and declares nothing missing.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "acquisition/trigger.h"

namespace blurmatch::acquisition {

class TriggerMatcher {
 public:
  struct Options {
    int64_t periodNs = 33333333;          // nominal trigger period
    int64_t missingAfterNs = 1000000000;  // no frame this long after its edge: missing
  };
  explicit TriggerMatcher(Options options);

  // Adds edges in firing order (timestamps not decreasing).
  void add(const std::vector<TriggerEdge>& edges);

  enum class ClockModel { kUnknown, kHost, kOffset };

  struct Match {
    std::vector<TriggerEdge> missing;    // triggers before the match that got no frame, in order
    std::optional<TriggerEdge> trigger;  // absent: no pending trigger explains this frame
    // The frame's start of exposure in host time (CLOCK_REALTIME), when the
    // camera gave a timestamp; the rule that matched it.
    std::optional<int64_t> exposureStartNs;
    bool byCameraClock = false;
  };
  // Matches a frame: `cameraTimestampNs` its camera timestamp (start of
  // exposure; 0 when the camera gave none), `arrivalNs` the host time its
  // first packet arrived.
  Match match(int64_t cameraTimestampNs, int64_t arrivalNs);

  // Pending triggers fired more than missingAfterNs before nowNs: missing,
  // removed, in order.
  std::vector<TriggerEdge> expire(int64_t nowNs);
  // Every pending trigger: missing (end of capture), in order.
  std::vector<TriggerEdge> takeAll();
  size_t pending() const { return pending_.size(); }

  ClockModel clockModel() const { return model_; }
  // host = camera + offsetNs (0 for kHost); nothing before the model is known.
  std::optional<int64_t> clockOffsetNs() const;
  // Forgets the clock model (a reopened camera may have restarted its clock).
  void resetClock();

 private:
  // Index into pending_ of the trigger nearest `hostNs` (the window above).
  std::optional<size_t> nearest(int64_t hostNs) const;
  // Index of the latest pending trigger at or before `hostNs`.
  std::optional<size_t> latestAtOrBefore(int64_t hostNs) const;

  Options options_;
  std::deque<TriggerEdge> pending_;
  ClockModel model_ = ClockModel::kUnknown;
  std::optional<int64_t> offsetNs_;            // kOffset
  std::optional<int64_t> minArrivalMinusCamera_;
};

}  // namespace blurmatch::acquisition

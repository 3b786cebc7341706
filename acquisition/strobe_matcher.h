// Pairs the strobe line's pulses (the camera's ExposureActive read back) with
// the frames they measured. Pure logic (no threads, no clocks), so that it is
// tested on its own: a pairing depends on timestamps and order alone, never
// on how long a thread waited.
//
// A frame answered the trigger fired at T; its pulse is the one starting
// nearest T within [T - 1 ms, T + period/2] (the exposure starts microseconds
// after the edge; 1 ms before it is allowed for clock jitter). The strobe
// reader delivers pulses in the order they started, so a delivered pulse
// starting at S says that every pulse starting before S is in too; the reader
// may also publish such a watermark itself (StrobeBatch::completeThroughNs).
// A frame's pulse is decided:
//   - by a candidate starting at or after T (any pulse still to come starts
//     later, so it is farther from T);
//   - by a candidate starting before T, once the watermark passes T + |d|;
//   - as "no pulse", once the watermark passes the window's end (a later
//     pulse came, or the reader says none is left);
//   - at the capture's end (final), with the pulses that came.
//
// PendingStrobeLines keeps the lines a writer writes in order while the front
// one's pulse is undecided: a line that needs no pulse (a missing trigger, an
// untriggered frame, every line where no strobe line is read) waits only
// behind those before it. Bounded: past `capacity` lines the oldest is
// released with what is there (counted as forced).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <utility>
#include <vector>

#include "acquisition/trigger.h"

namespace blurmatch::acquisition {

class StrobeMatcher {
 public:
  explicit StrobeMatcher(int64_t periodNs);

  // Pulses as the reader delivered them (in the order they started) and its watermark.
  void add(const StrobeBatch& batch);

  struct Decision {
    bool decided = false;
    std::optional<StrobePulse> pulse;  // when decided: the frame's pulse, or none
  };
  // The pulse of the frame of the trigger fired at `triggerNs`; frames are
  // asked in trigger order. A decided pulse is removed. `final`: nothing more
  // will be delivered (the capture's end, or a line released by force).
  Decision take(int64_t triggerNs, bool final);

  // Every pulse starting at or before this host time has been delivered.
  int64_t watermarkNs() const { return watermarkNs_; }
  size_t held() const { return pulses_.size(); }

 private:
  int64_t periodNs_;
  int64_t watermarkNs_ = 0;
  std::deque<StrobePulse> pulses_;  // delivered, not yet given to a frame
};

template <typename Line>
class PendingStrobeLines {
 public:
  struct Ready {
    Line line;
    bool wantedPulse = false;          // the line waited for a pulse
    std::optional<StrobePulse> pulse;  // its pulse, where it has one
    bool forced = false;               // released undecided (the queue was full)
  };

  PendingStrobeLines(int64_t periodNs, size_t capacity) : matcher_(periodNs), capacity_(capacity ? capacity : 1) {}

  // A line; with `triggerNs` it waits for the pulse of that trigger's frame.
  // Appends to `out` what is now ready, in order.
  void push(Line line, std::optional<int64_t> triggerNs, std::vector<Ready>& out) {
    lines_.push_back({std::move(line), triggerNs});
    release(out);
    while (lines_.size() > capacity_) {
      releaseFront(/*forced=*/true, out);
      release(out);
    }
  }
  // What the strobe reader delivered; appends to `out` what is now ready.
  void add(const StrobeBatch& batch, std::vector<Ready>& out) {
    matcher_.add(batch);
    release(out);
  }
  // The end: every line, each with the pulse that came for it (if one did).
  void finish(std::vector<Ready>& out) {
    while (!lines_.empty()) releaseFront(/*forced=*/false, out);
  }
  size_t size() const { return lines_.size(); }
  const StrobeMatcher& matcher() const { return matcher_; }

 private:
  struct Entry {
    Line line;
    std::optional<int64_t> triggerNs;
  };
  // Releases lines from the front while their pulse is decided.
  void release(std::vector<Ready>& out) {
    while (!lines_.empty()) {
      Entry& e = lines_.front();
      std::optional<StrobePulse> pulse;
      if (e.triggerNs) {
        StrobeMatcher::Decision d = matcher_.take(*e.triggerNs, false);
        if (!d.decided) return;
        pulse = d.pulse;
      }
      out.push_back({std::move(e.line), e.triggerNs.has_value(), pulse, false});
      lines_.pop_front();
    }
  }
  // Releases the front line with what has been delivered (the nearest
  // candidate, if any). `forced`: before the evidence (the queue was full).
  void releaseFront(bool forced, std::vector<Ready>& out) {
    Entry& e = lines_.front();
    Ready r{std::move(e.line), e.triggerNs.has_value(), std::nullopt, false};
    if (e.triggerNs) {
      r.pulse = matcher_.take(*e.triggerNs, true).pulse;
      r.forced = forced;
    }
    out.push_back(std::move(r));
    lines_.pop_front();
  }

  StrobeMatcher matcher_;
  size_t capacity_;
  std::deque<Entry> lines_;
};

}  // namespace blurmatch::acquisition

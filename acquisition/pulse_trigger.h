// A TriggerBackend that makes its pulses on a thread of its own with absolute
// CLOCK_MONOTONIC deadlines (no drift), timestamping each rising edge with
// CLOCK_REALTIME. A backend only says how to drive its line (setLevel).
#pragma once

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "acquisition/trigger.h"

namespace blurmatch::acquisition {

class PulseTrigger : public TriggerBackend {
 public:
  ~PulseTrigger() override;
  Status start(double rateHz, double widthUs) override;
  void stop() override;
  std::vector<TriggerEdge> takeEdges() override;
  std::vector<StrobePulse> takeStrobes() override;
  StrobeBatch takeStrobeBatch() override;
  bool readsStrobes() const override { return readsStrobes_; }
  bool settleStrobes(int limitMs) override;
  int64_t edgesFired() const override { return fired_.load(); }

 protected:
  // Drives the line; `edgeIndex` counts rising edges, `timestampNs` is the
  // CLOCK_REALTIME of the edge. An error stops the pulses (logged once).
  virtual Status setLevel(bool high, int64_t edgeIndex, int64_t timestampNs) = 0;
  // True for a line whose edges happen at their deadlines whatever the pulse
  // thread's lateness (the simulated wire, an ideal pulse generator: the
  // datagram may leave late, the edge it carries is on the schedule). False
  // for a real line, whose edge is when the line was driven.
  virtual bool edgesAtTheirDeadlines() const { return false; }
  // Called from the pulse thread after stop was asked, to leave the line low.
  virtual void finish() {}
  // The strobe reader (a thread of the backend's, reading the line's edges in
  // order): a pulse, complete; a rising edge (every pulse before it is in);
  // and the end of each pass over its input that found nothing more to read
  // (settleStrobes waits for one that began after it was called).
  void addStrobe(StrobePulse p);
  void strobeRose(int64_t startNs);
  void strobeInputDrained();
  // Set before the reader starts: the backend reads a strobe line.
  void setReadsStrobes() { readsStrobes_ = true; }
  // Subclasses with a destructor of their own must call this first in it.
  void stopPulses();

 private:
  void loop(double rateHz, double widthUs);
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<int64_t> fired_{0};
  std::mutex mutex_;
  std::vector<TriggerEdge> edges_;
  std::vector<StrobePulse> strobes_;
  int64_t strobeWatermarkNs_ = 0;  // every pulse starting at or before it has been added
  bool readsStrobes_ = false;
  int64_t strobePasses_ = 0;       // passes of the reader that ended with its input empty
  std::condition_variable strobePassed_;
};

}  // namespace blurmatch::acquisition

#include "acquisition/pulse_trigger.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "config/log.h"

namespace blurmatch::acquisition {
namespace {
int64_t nowNs(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}
void sleepUntil(int64_t monotonicNs) {
  timespec ts{};
  ts.tv_sec = monotonicNs / 1000000000LL;
  ts.tv_nsec = monotonicNs % 1000000000LL;
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}
}  // namespace

PulseTrigger::~PulseTrigger() { stopPulses(); }

Status PulseTrigger::start(double rateHz, double widthUs) {
  if (running_) return internalError("trigger started twice");
  if (!(rateHz > 0)) return invalidArgument("trigger rate " + std::to_string(rateHz) + " Hz is not positive");
  double periodUs = 1e6 / rateHz;
  if (!(widthUs > 0) || widthUs >= periodUs) {
    std::ostringstream s;
    s << "trigger pulse width " << widthUs << " us is not in (0, " << periodUs << ") us (the period at " << rateHz
      << " Hz)";
    return invalidArgument(s.str());
  }
  running_ = true;
  thread_ = std::thread([this, rateHz, widthUs] { loop(rateHz, widthUs); });
  BM_LOG(Trigger, Info) << name() << ": pulsing at " << rateHz << " Hz, " << widthUs << " us wide";
  return Status::ok();
}

void PulseTrigger::stopPulses() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void PulseTrigger::stop() { stopPulses(); }

void PulseTrigger::loop(double rateHz, double widthUs) {
  const int64_t periodNs = static_cast<int64_t>(std::llround(1e9 / rateHz));
  const int64_t widthNs = static_cast<int64_t>(std::llround(widthUs * 1e3));
  int64_t next = nowNs(CLOCK_MONOTONIC) + 1000000;  // first edge in 1 ms
  const bool onSchedule = edgesAtTheirDeadlines();
  const int64_t realtimeMinusMonotonic = nowNs(CLOCK_REALTIME) - nowNs(CLOCK_MONOTONIC);
  for (int64_t k = 0; running_; ++k) {
    sleepUntil(next);
    if (!running_) break;
    int64_t t = onSchedule ? next + realtimeMinusMonotonic : nowNs(CLOCK_REALTIME);
    // Recorded before the line moves, so that a reader never sees a frame of
    // this edge before the edge itself.
    {
      std::lock_guard<std::mutex> lock(mutex_);
      edges_.push_back({k, t});
    }
    fired_ = k + 1;
    Status s = setLevel(true, k, t);
    if (!s) {
      BM_LOG(Trigger, Error) << name() << ": " << s.message() << "; pulses stopped";
      break;
    }
    sleepUntil(next + widthNs);
    s = setLevel(false, k, onSchedule ? next + widthNs + realtimeMinusMonotonic : nowNs(CLOCK_REALTIME));
    if (!s) {
      BM_LOG(Trigger, Error) << name() << ": " << s.message() << "; pulses stopped";
      break;
    }
    next += periodNs;
    // If we fell behind by more than a period (a stalled machine), skip ahead
    // instead of firing a burst.
    int64_t now = nowNs(CLOCK_MONOTONIC);
    if (now > next + periodNs) next += ((now - next) / periodNs) * periodNs;
  }
  finish();
}

std::vector<TriggerEdge> PulseTrigger::takeEdges() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<TriggerEdge> out;
  out.swap(edges_);
  return out;
}

std::vector<StrobePulse> PulseTrigger::takeStrobes() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<StrobePulse> out;
  out.swap(strobes_);
  return out;
}

StrobeBatch PulseTrigger::takeStrobeBatch() {
  std::lock_guard<std::mutex> lock(mutex_);
  StrobeBatch b;
  b.pulses.swap(strobes_);
  b.completeThroughNs = strobeWatermarkNs_;
  return b;
}

void PulseTrigger::addStrobe(StrobePulse p) {
  std::lock_guard<std::mutex> lock(mutex_);
  strobes_.push_back(p);
  strobeWatermarkNs_ = std::max(strobeWatermarkNs_, p.startNs);
}

void PulseTrigger::strobeRose(int64_t startNs) {
  std::lock_guard<std::mutex> lock(mutex_);
  strobeWatermarkNs_ = std::max(strobeWatermarkNs_, startNs - 1);
}

void PulseTrigger::strobeInputDrained() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++strobePasses_;
  }
  strobePassed_.notify_all();
}

bool PulseTrigger::settleStrobes(int limitMs) {
  if (!readsStrobes_) return true;
  std::unique_lock<std::mutex> lock(mutex_);
  // The pass under way when called may have read its input before the call:
  // the one after it began after the call.
  const int64_t until = strobePasses_ + 2;
  return strobePassed_.wait_for(lock, std::chrono::milliseconds(limitMs), [&] { return strobePasses_ >= until; });
}

}  // namespace blurmatch::acquisition

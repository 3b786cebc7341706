#include "acquisition/strobe_matcher.h"

#include <algorithm>
#include <cstdlib>

namespace blurmatch::acquisition {
namespace {
constexpr int64_t kStrobeEarlyNs = 1000000;  // a pulse may start this much before its trigger (clock jitter)
}

StrobeMatcher::StrobeMatcher(int64_t periodNs) : periodNs_(std::max<int64_t>(periodNs, 1)) {}

void StrobeMatcher::add(const StrobeBatch& batch) {
  for (const StrobePulse& p : batch.pulses) {
    pulses_.push_back(p);
    watermarkNs_ = std::max(watermarkNs_, p.startNs);
  }
  watermarkNs_ = std::max(watermarkNs_, batch.completeThroughNs);
}

StrobeMatcher::Decision StrobeMatcher::take(int64_t triggerNs, bool final) {
  // Pulses that started more than a period before this trigger belong to no
  // frame still to come (frames are asked in trigger order).
  while (!pulses_.empty() && pulses_.front().startNs < triggerNs - periodNs_) pulses_.pop_front();
  const int64_t late = periodNs_ / 2;
  auto best = pulses_.end();
  for (auto it = pulses_.begin(); it != pulses_.end(); ++it) {
    const int64_t d = it->startNs - triggerNs;
    if (d > late) break;  // in order of start: the rest are later still
    if (d < -kStrobeEarlyNs) continue;
    if (best == pulses_.end() || std::llabs(d) < std::llabs(best->startNs - triggerNs)) best = it;
  }
  Decision out;
  if (best != pulses_.end()) {
    const int64_t d = best->startNs - triggerNs;
    // A pulse still to come starts after the watermark: nearer only if it
    // starts before triggerNs + |d|.
    out.decided = d >= 0 || final || watermarkNs_ >= triggerNs - d;
    if (out.decided) {
      out.pulse = *best;
      pulses_.erase(best);
    }
    return out;
  }
  out.decided = final || watermarkNs_ >= triggerNs + late;
  return out;
}

}  // namespace blurmatch::acquisition

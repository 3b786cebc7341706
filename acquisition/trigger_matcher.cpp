#include "acquisition/trigger_matcher.h"

#include <algorithm>
#include <cstdlib>

namespace blurmatch::acquisition {
namespace {
constexpr int64_t kHostClockWindowNs = 1000000000;  // |arrival - camera| below this: the host's clock
}

TriggerMatcher::TriggerMatcher(Options options) : options_(options) {
  if (options_.periodNs <= 0) options_.periodNs = 1;
}

void TriggerMatcher::add(const std::vector<TriggerEdge>& edges) {
  for (const auto& e : edges) pending_.push_back(e);
}

std::optional<int64_t> TriggerMatcher::clockOffsetNs() const {
  if (model_ == ClockModel::kHost) return 0;
  return offsetNs_;
}

void TriggerMatcher::resetClock() {
  model_ = ClockModel::kUnknown;
  offsetNs_.reset();
  minArrivalMinusCamera_.reset();
}

std::optional<size_t> TriggerMatcher::nearest(int64_t hostNs) const {
  // Late: up to half a period. Early: on the host's clock an exposure cannot
  // start before its edge (1 ms allowed for timestamping granularity); on an
  // estimated offset the error goes both ways.
  const int64_t late = options_.periodNs / 2;
  const int64_t early = model_ == ClockModel::kHost ? std::min<int64_t>(1000000, late) : late;
  std::optional<size_t> best;
  int64_t bestDistance = 0;
  for (size_t i = 0; i < pending_.size(); ++i) {
    const int64_t t = pending_[i].timestampNs;
    if (t > hostNs + early) break;
    const int64_t d = std::llabs(t - hostNs);
    if (hostNs - t <= late && (!best || d < bestDistance)) {
      best = i;
      bestDistance = d;
    }
  }
  return best;
}

std::optional<size_t> TriggerMatcher::latestAtOrBefore(int64_t hostNs) const {
  std::optional<size_t> k;
  for (size_t i = 0; i < pending_.size() && pending_[i].timestampNs <= hostNs; ++i) k = i;
  return k;
}

TriggerMatcher::Match TriggerMatcher::match(int64_t cameraTimestampNs, int64_t arrivalNs) {
  Match m;
  std::optional<size_t> k;
  if (cameraTimestampNs > 0) {
    const int64_t arrivalMinusCamera = arrivalNs - cameraTimestampNs;
    if (model_ == ClockModel::kUnknown)
      model_ = std::llabs(arrivalMinusCamera) < kHostClockWindowNs ? ClockModel::kHost : ClockModel::kOffset;
    minArrivalMinusCamera_ = std::min(minArrivalMinusCamera_.value_or(arrivalMinusCamera), arrivalMinusCamera);
    if (model_ == ClockModel::kOffset && !offsetNs_) {
      // The first frame: the camera's first exposure answers the first trigger.
      if (auto first = latestAtOrBefore(arrivalNs); first && !pending_.empty())
        offsetNs_ = pending_.front().timestampNs - cameraTimestampNs;
    }
    if (model_ == ClockModel::kOffset && offsetNs_) offsetNs_ = std::min(*offsetNs_, *minArrivalMinusCamera_);
    if (auto offset = clockOffsetNs()) {
      m.exposureStartNs = cameraTimestampNs + *offset;
      m.byCameraClock = true;
      k = nearest(*m.exposureStartNs);
    }
  }
  if (!m.byCameraClock) k = latestAtOrBefore(arrivalNs);
  if (!k) return m;
  for (size_t i = 0; i < *k; ++i) m.missing.push_back(pending_[i]);
  m.trigger = pending_[*k];
  pending_.erase(pending_.begin(), pending_.begin() + static_cast<long>(*k) + 1);
  // Follow the camera clock's drift: the matched pair gives the offset anew.
  if (m.byCameraClock && model_ == ClockModel::kOffset)
    offsetNs_ = std::min(m.trigger->timestampNs - cameraTimestampNs, *minArrivalMinusCamera_);
  return m;
}

std::vector<TriggerEdge> TriggerMatcher::expire(int64_t nowNs) {
  std::vector<TriggerEdge> out;
  while (!pending_.empty() && nowNs - pending_.front().timestampNs > options_.missingAfterNs) {
    out.push_back(pending_.front());
    pending_.pop_front();
  }
  return out;
}

std::vector<TriggerEdge> TriggerMatcher::takeAll() {
  std::vector<TriggerEdge> out(pending_.begin(), pending_.end());
  pending_.clear();
  return out;
}

}  // namespace blurmatch::acquisition

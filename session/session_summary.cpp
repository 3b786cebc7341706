#include "session/session_summary.h"

#include <algorithm>
#include <map>

#include "config/validators.h"

namespace blurmatch::session {

namespace {

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace

SessionSummary summarize(const SessionReader& reader) {
  SessionSummary s;
  const auto& frames = reader.frames();
  s.frameCount = static_cast<int64_t>(frames.size());
  std::map<std::string, int64_t> counts;
  std::vector<double> exposures;
  std::vector<std::pair<int64_t, int64_t>> timestamps;
  for (const FrameRecord& f : frames) {
    if (f.timestampNs) timestamps.emplace_back(f.index, *f.timestampNs);
    ++counts[f.status];
    if (f.exposureUs) exposures.push_back(*f.exposureUs);
    if (f.timestampNs) {
      if (!s.firstTimestampNs) s.firstTimestampNs = *f.timestampNs;
      s.lastTimestampNs = *f.timestampNs;
      ++s.timestampCount;
    }
  }
  s.framesByStatus.assign(counts.begin(), counts.end());
  std::stable_sort(s.framesByStatus.begin(), s.framesByStatus.end(), [](const auto& a, const auto& b) {
    if ((a.first == "ok") != (b.first == "ok")) return a.first == "ok";
    return a.second > b.second;
  });
  if (!frames.empty()) {
    s.firstIndex = frames.front().index;
    s.lastIndex = frames.back().index;
    s.indexGaps = *s.lastIndex - *s.firstIndex + 1 - s.frameCount;
  }
  if (!exposures.empty()) {
    RangeStats r;
    r.count = static_cast<int64_t>(exposures.size());
    r.min = *std::min_element(exposures.begin(), exposures.end());
    r.max = *std::max_element(exposures.begin(), exposures.end());
    r.median = median(exposures);
    s.exposureUs = r;
  }
  const validators::TimestampFindings series = validators::timestampSeries(timestamps);
  s.spanS = series.spanS;
  s.timestampProblem = series.describe();
  if (s.timestampCount >= 2 && series.monotonic() && !series.spanAbsurd && s.spanS > 0)
    s.meanFps = static_cast<double>(s.timestampCount - 1) / s.spanS;
  s.truthLines = static_cast<int64_t>(reader.truth().size());
  return s;
}

std::string describeFramesByStatus(const SessionSummary& summary) {
  if (summary.frameCount == 0) return "no frames";
  std::string out = std::to_string(summary.frameCount) + (summary.frameCount == 1 ? " frame: " : " frames: ");
  for (size_t i = 0; i < summary.framesByStatus.size(); ++i) {
    if (i) out += ", ";
    out += std::to_string(summary.framesByStatus[i].second) + " " + summary.framesByStatus[i].first;
  }
  return out;
}

}  // namespace blurmatch::session

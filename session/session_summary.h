// What `blurmatch info` reports about a session: frames by status, exposures,
// time span. Computed from an open SessionReader; never fails.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "session/session.h"

namespace blurmatch::session {

struct RangeStats {
  double min = 0, median = 0, max = 0;
  int64_t count = 0;  // frames that carry the value
};

struct SessionSummary {
  int64_t frameCount = 0;
  // (status, frames) with "ok" first, then by count (most first), then by name.
  std::vector<std::pair<std::string, int64_t>> framesByStatus;
  std::optional<int64_t> firstIndex, lastIndex;
  int64_t indexGaps = 0;  // indices between first and last that have no line
  std::optional<RangeStats> exposureUs;  // over the frames with exposure_us
  // Timestamps of the frames that have one: first, last, and the mean rate.
  std::optional<int64_t> firstTimestampNs, lastTimestampNs;
  int64_t timestampCount = 0;
  std::optional<double> meanFps;  // (count - 1) / span; absent with < 2 timestamps, no span, or timestamps not in order
  double spanS = 0;               // last - first, computed without overflow
  // What is wrong with the series (running backwards, repeating, an absurd span;
  // config/validators.h), empty when nothing is.
  std::string timestampProblem;
  int64_t truthLines = 0;
};

SessionSummary summarize(const SessionReader& reader);

// "120 frames: 118 ok, 2 incomplete", "1 frame: 1 ok", "no frames".
std::string describeFramesByStatus(const SessionSummary& summary);

}  // namespace blurmatch::session

// The merged results of a batch, rebuilt from its items' folders alone:
// DIR/summary.json, DIR/summary.csv (one row an item) and DIR/report/index.html
// (per rig and camera, each quantity against the session's start, with its trend
// and the sessions where it changed; for simulated scenes, the accuracy against
// the truth per grid point). docs/batch.md lists every field.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace blurmatch::batch {

inline constexpr const char* kSummaryFormat = "blurmatch.batch-summary/1";
// DIR/.summary-rows.json: each row of the last summary with the stamp of what it
// was read from (the item's record, its outputs' sizes and times), so that a
// rerun reads each item's record, not all its outputs. A cache only.
inline constexpr const char* kSummaryRowsFile = ".summary-rows.json";
inline constexpr const char* kSummaryRowsFormat = "blurmatch.batch-summary-rows/1";

// One item's row. Numbers are NaN where the item has none (its step did not
// run, or failed); `fitted` holds the diagnosis' fitted effect parameters
// ("response_curve.gamma": 2.2), `named` the effect it named as missing.
struct SummaryRow {
  std::string id, kind, rig, camera, source, status, failure, failedStep, message;
  int64_t sessionStartNs = 0;  // the first frame's host (else camera) timestamp; 0: unknown
  int64_t frames = 0, framesNotOk = 0, framesEstimated = 0;
  double rMedianPx = NAN, rIqrPx = NAN, lMedianPx = NAN, lIqrPx = NAN, mtf50Median = NAN;
  double chi2Dof = NAN;
  std::string named;  // verdict.missing_effect, "" for none
  bool unexplained = false;
  nlohmann::ordered_json fitted = nlohmann::ordered_json::object();  // "effect.param": value (the model's and the named one's)
  double rErrorMedianPx = NAN, lErrorMedianPx = NAN, rCoverage = NAN, lCoverage = NAN;
  double seconds = NAN;  // the item's wall time (left out of comparisons)
};

struct Summary {
  std::vector<SummaryRow> rows;  // by id
  int ok = 0, failed = 0;
};

// Reads every DIR/items/<id>/item.json (temporaries and earlier attempts aside)
// with the outputs beside it (estimate.json, diagnosis.json, truth.json), or
// the row DIR/.summary-rows.json kept for it while the record and those
// outputs' sizes and times are the same; writes that cache back. An unreadable
// record is a row with status "failed" and the reason. NotFound when DIR has
// no items folder.
Expected<Summary> buildSummary(const std::filesystem::path& batchDir);

nlohmann::ordered_json toJson(const Summary& s);
std::string toCsv(const Summary& s);
// The HTML report (self-contained: inline SVG and CSS, no script, no network).
std::string toHtml(const Summary& s, const std::string& title);

// Writes DIR/summary.json, DIR/summary.csv and DIR/report/index.html, each atomically.
Status writeSummary(const std::filesystem::path& batchDir, const Summary& s);

// A least-squares line through (days, value): slope per day, and how many points.
struct Trend {
  double perDay = NAN;
  int points = 0;
};
Trend fitTrend(const std::vector<double>& days, const std::vector<double>& values);
// Indices i >= 1 where the series steps: after the drift (the median of the
// successive slopes) is taken out, the mean of up to 5 values from i on
// differs from that of up to 5 before by more than 4 sd of a value's noise,
// more than minStep and more than a quarter of the series' largest step, and
// more than at any index within 4 of i (one mark a step). NaN values are skipped.
std::vector<size_t> changePoints(const std::vector<double>& days, const std::vector<double>& values, double minStep);

}  // namespace blurmatch::batch

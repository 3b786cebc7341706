// The batch report: per rig and camera, each quantity against the session's
// start, with its trend and the sessions where it changed. Reads a Summary.
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include "batch/summary.h"

namespace blurmatch::batch {
namespace {

std::string esc(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string fmt(double v, int precision = 3) {
  if (!std::isfinite(v)) return "&ndash;";
  std::ostringstream o;
  o << std::fixed << std::setprecision(precision) << v;
  return o.str();
}

std::string fmtSigned(double v, int precision = 3) {
  if (!std::isfinite(v)) return "&ndash;";
  std::ostringstream o;
  o << std::showpos << std::fixed << std::setprecision(precision) << v;
  return o.str();
}

std::string dateOf(int64_t ns) {
  if (ns <= 0) return "?";
  const std::time_t t = std::time_t(ns / 1000000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M", &tm);
  return buf;
}

std::string domId(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' ? c : '_';
  return out;
}

struct Series {
  std::string key, label, unit;
  std::vector<double> values;
  double minStep = 0;  // a change smaller than this is not marked
};

// One quantity against days since the first session; changed sessions in red.
std::string plot(const Series& s, const std::vector<double>& days, const std::vector<std::string>& ids,
                 const std::vector<size_t>& changed, const std::string& group) {
  const int w = 520, h = 170, left = 58, right = 12, top = 22, bottom = 30;
  double x0 = 0, x1 = 1, y0 = INFINITY, y1 = -INFINITY;
  for (double d : days) x1 = std::max(x1, d);
  for (double v : s.values)
    if (std::isfinite(v)) y0 = std::min(y0, v), y1 = std::max(y1, v);
  std::ostringstream o;
  o << "<figure class='plot' id='plot-" << domId(group) << "-" << domId(s.key) << "'><svg xmlns='http://www.w3.org/2000/svg' width='" << w
    << "' height='" << h << "'>";
  o << "<text x='" << left << "' y='14' class='title'>" << esc(s.label) << (s.unit.empty() ? "" : " (" + s.unit + ")")
    << "</text>";
  if (!std::isfinite(y0)) {
    o << "<text x='" << left << "' y='" << h / 2 << "'>no values</text></svg></figure>";
    return o.str();
  }
  if (y1 - y0 < 1e-9) y0 -= 0.5, y1 += 0.5;
  const double pad = 0.08 * (y1 - y0);
  y0 -= pad, y1 += pad;
  const auto X = [&](double d) { return left + (d - x0) / (x1 - x0) * (w - left - right); };
  const auto Y = [&](double v) { return top + (y1 - v) / (y1 - y0) * (h - top - bottom); };
  o << "<rect x='" << left << "' y='" << top << "' width='" << (w - left - right) << "' height='" << (h - top - bottom)
    << "' class='frame'/>";
  for (int k = 0; k <= 2; ++k) {
    const double v = y0 + (y1 - y0) * k / 2.0;
    o << "<text x='" << left - 4 << "' y='" << Y(v) + 4 << "' text-anchor='end' class='tick'>" << fmt(v, 3) << "</text>";
  }
  o << "<text x='" << left << "' y='" << h - 8 << "' class='tick'>day 0</text>";
  o << "<text x='" << w - right << "' y='" << h - 8 << "' text-anchor='end' class='tick'>day " << fmt(x1, 1) << "</text>";
  const Trend t = fitTrend(days, s.values);
  if (std::isfinite(t.perDay)) {
    double mx = 0, my = 0;
    int n = 0;
    for (size_t i = 0; i < days.size(); ++i)
      if (std::isfinite(s.values[i])) mx += days[i], my += s.values[i], ++n;
    mx /= n, my /= n;
    o << "<line class='trend' x1='" << X(x0) << "' y1='" << Y(my + t.perDay * (x0 - mx)) << "' x2='" << X(x1)
      << "' y2='" << Y(my + t.perDay * (x1 - mx)) << "'/>";
  }
  std::string path;
  for (size_t i = 0; i < days.size(); ++i) {
    if (!std::isfinite(s.values[i])) continue;
    path += (path.empty() ? "M" : " L") + fmt(X(days[i]), 1) + "," + fmt(Y(s.values[i]), 1);
  }
  o << "<path class='series' d='" << path << "'/>";
  const std::set<size_t> ch(changed.begin(), changed.end());
  for (size_t i = 0; i < days.size(); ++i) {
    if (!std::isfinite(s.values[i])) continue;
    const bool c = ch.count(i) > 0;
    o << "<circle cx='" << fmt(X(days[i]), 1) << "' cy='" << fmt(Y(s.values[i]), 1) << "' r='" << (c ? 5 : 3)
      << "' class='" << (c ? "point changed" : "point") << "' data-item='" << esc(ids[i]) << "'><title>" << esc(ids[i])
      << ": " << fmt(s.values[i], 4) << "</title></circle>";
  }
  o << "</svg></figure>";
  return o.str();
}

const char* kStyle =
    "body{font-family:sans-serif;margin:24px;color:#222;max-width:1200px}"
    "table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px;"
    "text-align:right}th{background:#f2f2f2}td.t{text-align:left}"
    ".failed{color:#b00}.changed{fill:#d00}.point{fill:#1f5fa8}.series{fill:none;stroke:#1f5fa8;stroke-width:1.2}"
    ".trend{stroke:#999;stroke-dasharray:4 3}.frame{fill:none;stroke:#bbb}.title{font-size:13px;font-weight:bold}"
    ".tick{font-size:11px;fill:#555}figure{display:inline-block;margin:4px}section{border-top:2px solid #ddd;"
    "margin-top:18px}.note{color:#555;font-size:13px}";

}  // namespace

std::string toHtml(const Summary& s, const std::string& title) {
  std::ostringstream o;
  o << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>blurmatch batch " << esc(title)
    << "</title><style>" << kStyle << "</style></head><body>";
  o << "<h1>blurmatch batch: " << esc(title) << "</h1>";
  o << "<p id='counts'><span id='items'>" << s.rows.size() << "</span> items: <span id='ok'>" << s.ok
    << "</span> ok, <span id='failed'>" << s.failed << "</span> failed.</p>";

  // Failed items first: what a user must act on.
  if (s.failed > 0) {
    o << "<h2>Failed items</h2><table id='failed-items'><tr><th>item</th><th>step</th><th>failure</th><th>message</th></tr>";
    for (const auto& r : s.rows)
      if (r.status != "ok")
        o << "<tr class='failed'><td class='t'>" << esc(r.id) << "</td><td class='t'>" << esc(r.failedStep)
          << "</td><td class='t'>" << esc(r.failure) << "</td><td class='t'>" << esc(r.message) << "</td></tr>";
    o << "</table><p class='note'>Each item's log is items/&lt;id&gt;/log.txt.</p>";
  }

  // Per rig and camera, over time.
  std::map<std::pair<std::string, std::string>, std::vector<const SummaryRow*>> groups;
  for (const auto& r : s.rows)
    if (r.status == "ok" && r.sessionStartNs > 0) groups[{r.rig, r.camera}].push_back(&r);
  o << "<h2>Trends per rig and camera</h2>";
  if (groups.empty()) o << "<p class='note'>No item with a session start time.</p>";
  for (auto& [key, rows] : groups) {
    std::sort(rows.begin(), rows.end(), [](const SummaryRow* a, const SummaryRow* b) {
      return a->sessionStartNs != b->sessionStartNs ? a->sessionStartNs < b->sessionStartNs : a->id < b->id;
    });
    const std::string group = key.first + "-" + key.second;
    std::vector<double> days;
    std::vector<std::string> ids;
    for (const auto* r : rows) {
      days.push_back(double(r->sessionStartNs - rows.front()->sessionStartNs) / 86400e9);
      ids.push_back(r->id);
    }
    std::vector<Series> series = {{"r", "median defocus radius r", "px", {}, 0.05},
                                  {"l", "median motion half-length l", "px", {}, 0.05},
                                  {"r_iqr", "spread of r (IQR)", "px", {}, 0.05},
                                  {"mtf50", "median MTF50", "cy/px", {}, 0.03},
                                  {"chi2", "chi2/dof of the model", "", {}, 0.1},
                                  {"lost", "frames not ok", "", {}, 0.5}};
    std::set<std::string> fittedKeys;
    for (const auto* r : rows)
      for (auto it = r->fitted.begin(); it != r->fitted.end(); ++it) fittedKeys.insert(it.key());
    for (const auto& k : fittedKeys) series.push_back({"fit_" + k, "fitted " + k, "", {}, 0.05});
    for (const auto* r : rows) {
      series[0].values.push_back(r->rMedianPx);
      series[1].values.push_back(r->lMedianPx);
      series[2].values.push_back(r->rIqrPx);
      series[3].values.push_back(r->mtf50Median);
      series[4].values.push_back(r->chi2Dof);
      series[5].values.push_back(double(r->framesNotOk));
      size_t k = 6;
      for (const auto& f : fittedKeys) {
        series[k++].values.push_back(r->fitted.contains(f) ? r->fitted[f].get<double>() : NAN);
      }
    }
    // A session where the named effect differs from the session before is a change too.
    std::vector<size_t> effectChanges;
    for (size_t i = 1; i < rows.size(); ++i)
      if (rows[i]->named != rows[i - 1]->named) effectChanges.push_back(i);

    o << "<section class='group' id='group-" << domId(group) << "'><h3>rig " << esc(key.first) << ", camera "
      << esc(key.second) << "</h3>";
    o << "<p>" << rows.size() << " sessions, " << dateOf(rows.front()->sessionStartNs) << " to "
      << dateOf(rows.back()->sessionStartNs) << " UTC.</p>";
    o << "<table class='trends'><tr><th>quantity</th><th>first</th><th>last</th><th>trend per day</th><th>changed at</th></tr>";
    std::vector<std::vector<size_t>> changes;
    for (const auto& se : series) {
      changes.push_back(changePoints(days, se.values, se.minStep));
      double first = NAN, last = NAN;
      for (double v : se.values)
        if (std::isfinite(v)) {
          if (!std::isfinite(first)) first = v;
          last = v;
        }
      const Trend t = fitTrend(days, se.values);
      o << "<tr><td class='t'>" << esc(se.label) << "</td><td>" << fmt(first) << "</td><td>" << fmt(last)
        << "</td><td id='trend-" << domId(group) << "-" << domId(se.key) << "'>" << fmtSigned(t.perDay, 4)
        << "</td><td class='t' id='changes-" << domId(group) << "-" << domId(se.key) << "'>";
      for (size_t c = 0; c < changes.back().size(); ++c)
        o << (c ? ", " : "") << esc(ids[changes.back()[c]]) << " (" << dateOf(rows[changes.back()[c]]->sessionStartNs)
          << ")";
      o << "</td></tr>";
    }
    o << "<tr><td class='t'>named effect</td><td class='t'>" << esc(rows.front()->named.empty() ? "none" : rows.front()->named)
      << "</td><td class='t'>" << esc(rows.back()->named.empty() ? "none" : rows.back()->named)
      << "</td><td></td><td class='t' id='changes-" << domId(group) << "-named'>";
    for (size_t c = 0; c < effectChanges.size(); ++c)
      o << (c ? ", " : "") << esc(ids[effectChanges[c]]) << " (" << dateOf(rows[effectChanges[c]]->sessionStartNs) << ": "
        << esc(rows[effectChanges[c] - 1]->named.empty() ? "none" : rows[effectChanges[c] - 1]->named) << " &rarr; "
        << esc(rows[effectChanges[c]]->named.empty() ? "none" : rows[effectChanges[c]]->named) << ")";
    o << "</td></tr></table>";
    for (size_t k = 0; k < series.size(); ++k) {
      std::vector<size_t> marked = changes[k];
      if (k == 4 || k >= 6) marked.insert(marked.end(), effectChanges.begin(), effectChanges.end());
      o << plot(series[k], days, ids, marked, group);
    }
    o << "<details><summary>sessions</summary><table><tr><th>item</th><th>start (UTC)</th><th>frames</th><th>not ok</th>"
         "<th>r</th><th>l</th><th>chi2/dof</th><th>named effect</th></tr>";
    for (const auto* r : rows)
      o << "<tr><td class='t'>" << esc(r->id) << "</td><td class='t'>" << dateOf(r->sessionStartNs) << "</td><td>"
        << r->frames << "</td><td>" << r->framesNotOk << "</td><td>" << fmt(r->rMedianPx) << "</td><td>"
        << fmt(r->lMedianPx) << "</td><td>" << fmt(r->chi2Dof) << "</td><td class='t'>" << esc(r->named) << "</td></tr>";
    o << "</table></details></section>";
  }

  // Simulated items: accuracy against the truth, one row per grid point.
  bool anyTruth = false;
  for (const auto& r : s.rows) anyTruth |= std::isfinite(r.rErrorMedianPx);
  if (anyTruth) {
    o << "<h2>Accuracy against the simulator's truth</h2><table id='accuracy'><tr><th>item</th><th>grid point</th>"
         "<th>frames</th><th>median |r err| (px)</th><th>median |l err| (px)</th><th>r coverage 95 %</th>"
         "<th>l coverage 95 %</th></tr>";
    for (const auto& r : s.rows) {
      if (!std::isfinite(r.rErrorMedianPx)) continue;
      const size_t open = r.source.find(" (");
      o << "<tr><td class='t'>" << esc(r.id) << "</td><td class='t'>"
        << esc(open == std::string::npos ? "" : r.source.substr(open + 2, r.source.size() - open - 3)) << "</td><td>"
        << r.framesEstimated << "</td><td>" << fmt(r.rErrorMedianPx) << "</td><td>" << fmt(r.lErrorMedianPx)
        << "</td><td>" << fmt(100 * r.rCoverage, 1) << "</td><td>" << fmt(100 * r.lCoverage, 1) << "</td></tr>";
    }
    o << "</table>";
  }
  o << "<p class='note'>Rebuilt from the items by <code>blurmatch batch report DIR</code>; the numbers are in "
       "summary.json and summary.csv beside this folder (docs/batch.md).</p></body></html>\n";
  return o.str();
}

}  // namespace blurmatch::batch

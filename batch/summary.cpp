#include "batch/summary.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <optional>
#include <sstream>

#include "batch/item.h"
#include "batch/sha256.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"

namespace blurmatch::batch {
namespace fs = std::filesystem;
using nlohmann::json;
using nlohmann::ordered_json;

namespace {

double medianOf(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The interquartile range (linear interpolation between order statistics).
double iqrOf(std::vector<double> v) {
  if (v.size() < 2) return v.empty() ? NAN : 0.0;
  std::sort(v.begin(), v.end());
  const auto q = [&](double p) {
    const double x = p * double(v.size() - 1);
    const size_t lo = size_t(std::floor(x));
    const size_t hi = std::min(lo + 1, v.size() - 1);
    return v[lo] + (x - double(lo)) * (v[hi] - v[lo]);
  };
  return q(0.75) - q(0.25);
}

Expected<json> readJson(const fs::path& p) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(p, limits::kReportJsonBytes));
  return parseJsonStrict(text, p.string());
}

double num(const json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number()) return NAN;
  return j[key].get<double>();
}

void readEstimate(const json& est, SummaryRow& row) {
  std::vector<double> r, l, mtf;
  for (const auto& f : est.value("frames", json::array())) {
    if (f.value("status", "") != "ok" || !f.contains("psf")) continue;
    r.push_back(num(f["psf"], "r_px"));
    l.push_back(num(f["psf"], "l_px"));
    if (f.contains("mtf50") && f["mtf50"].is_object()) {
      std::vector<double> sides;
      for (const auto& s : f["mtf50"].value("sides", json::array())) {
        const double v = num(s, "cy_per_px");
        if (std::isfinite(v)) sides.push_back(v);
      }
      if (!sides.empty()) mtf.push_back(medianOf(sides));
    }
  }
  row.framesEstimated = int64_t(r.size());
  row.rMedianPx = medianOf(r);
  row.rIqrPx = iqrOf(r);
  row.lMedianPx = medianOf(l);
  row.lIqrPx = iqrOf(l);
  row.mtf50Median = medianOf(mtf);
}

void readDiagnosis(const json& d, SummaryRow& row) {
  row.chi2Dof = num(d, "chi2_dof");
  if (d.contains("verdict") && d["verdict"].is_object()) {
    const json& v = d["verdict"];
    if (v.contains("missing_effect") && v["missing_effect"].is_string()) row.named = v["missing_effect"].get<std::string>();
    row.unexplained = v.value("unexplained", false);
  }
  const auto addParams = [&row](const std::string& effect, const json& params) {
    if (!params.is_object()) return;
    for (auto it = params.begin(); it != params.end(); ++it) {
      if (it.key().size() > 6 && it.key().compare(it.key().size() - 6, 6, "_sigma") == 0) continue;
      if (it.value().is_number()) row.fitted[effect + "." + it.key()] = it.value().get<double>();
    }
  };
  if (d.contains("params") && d["params"].is_object())
    for (auto it = d["params"].begin(); it != d["params"].end(); ++it) addParams(it.key(), it.value());
  // The effect named as missing, at the values its refit found.
  if (!row.named.empty())
    for (const auto& c : d.value("candidates", json::array()))
      if (c.value("effect", "") == row.named) {
        addParams(row.named, c.value("params", json()));
        break;
      }
}

SummaryRow rowFor(const fs::path& dir, const Expected<json>& rj) {
  SummaryRow row;
  row.id = dir.filename().string();
  auto rec = rj ? itemRecordFromJson(*rj, (dir / kItemFile).string()) : Expected<ItemRecord>(rj.status());
  if (!rec) {
    row.status = "failed";
    row.failure = "record";
    row.message = rec.status().message();
    return row;
  }
  const json def = rj && rj->contains("item") ? (*rj)["item"] : json::object();
  const json facts = rj && rj->contains("session_facts") ? (*rj)["session_facts"] : json::object();
  row.kind = def.value("kind", "");
  row.rig = def.value("rig", "");
  row.camera = def.value("camera", "");
  row.source = def.value("source", "");
  row.status = rec->status;
  row.failure = rec->failure;
  row.failedStep = rec->failedStep;
  row.message = rec->message;
  row.seconds = rec->seconds;
  row.sessionStartNs = facts.value("start_ns", int64_t(0));
  row.frames = facts.value("frames", int64_t(0));
  row.framesNotOk = facts.value("frames_not_ok", int64_t(0));
  if (auto est = readJson(dir / "estimate.json")) readEstimate(*est, row);
  if (auto d = readJson(dir / "diagnosis.json")) readDiagnosis(*d, row);
  if (auto t = readJson(dir / "truth.json")) {
    row.rErrorMedianPx = num(*t, "r_abs_error_median_px");
    row.lErrorMedianPx = num(*t, "l_abs_error_median_px");
    row.rCoverage = num(*t, "r_coverage95");
    row.lCoverage = num(*t, "l_coverage95");
  }
  return row;
}

ordered_json numJ(double v) { return std::isfinite(v) ? ordered_json(v) : ordered_json(); }

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string csvNum(double v) {
  if (!std::isfinite(v)) return "";
  std::ostringstream o;
  o << std::setprecision(10) << v;
  return o.str();
}

// What a row is read from: the item's record (its bytes: every attempt writes
// a new one) and the size and modification time of each output it reads.
std::string rowStamp(const fs::path& dir, const std::string& recordText) {
  std::string stamp = sha256Hex(recordText);
  for (const char* f : {"estimate.json", "diagnosis.json", "truth.json"}) {
    std::error_code ec;
    const auto size = fs::file_size(dir / f, ec);
    if (ec) {
      stamp += ";-";
      continue;
    }
    const auto mtime = fs::last_write_time(dir / f, ec).time_since_epoch().count();
    stamp += ";" + std::to_string(size) + ":" + std::to_string(mtime);
  }
  return stamp;
}

double numOrNan(const json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

// A row as rowToJson wrote it; nothing where it is not one.
std::optional<SummaryRow> rowFromJson(const json& j) {
  if (!j.is_object()) return std::nullopt;
  try {
    SummaryRow r;
    r.id = j.at("id").get<std::string>();
    r.kind = j.at("kind").get<std::string>();
    r.rig = j.at("rig").get<std::string>();
    r.camera = j.at("camera").get<std::string>();
    r.source = j.at("source").get<std::string>();
    r.status = j.at("status").get<std::string>();
    r.failure = j.at("failure").get<std::string>();
    r.failedStep = j.at("failed_step").get<std::string>();
    r.message = j.at("message").get<std::string>();
    r.sessionStartNs = j.at("session_start_ns").get<int64_t>();
    r.frames = j.at("frames").get<int64_t>();
    r.framesNotOk = j.at("frames_not_ok").get<int64_t>();
    r.framesEstimated = j.at("frames_estimated").get<int64_t>();
    r.rMedianPx = numOrNan(j, "r_median_px");
    r.rIqrPx = numOrNan(j, "r_iqr_px");
    r.lMedianPx = numOrNan(j, "l_median_px");
    r.lIqrPx = numOrNan(j, "l_iqr_px");
    r.mtf50Median = numOrNan(j, "mtf50_median_cy_per_px");
    r.chi2Dof = numOrNan(j, "chi2_dof");
    r.named = j.at("named_effect").is_string() ? j["named_effect"].get<std::string>() : std::string();
    r.unexplained = j.at("unexplained").get<bool>();
    // The fitted values in the order they were written (the cache keeps them as an array of pairs).
    if (!j.at("fitted").is_array()) return std::nullopt;
    for (const auto& kv : j["fitted"]) r.fitted[kv.at(0).get<std::string>()] = kv.at(1).get<double>();
    r.rErrorMedianPx = numOrNan(j, "r_abs_error_median_px");
    r.lErrorMedianPx = numOrNan(j, "l_abs_error_median_px");
    r.rCoverage = numOrNan(j, "r_coverage95");
    r.lCoverage = numOrNan(j, "l_coverage95");
    r.seconds = numOrNan(j, "seconds");
    return r;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace

ordered_json rowToJson(const SummaryRow& r);

namespace {

// A row for the cache: as in summary.json, the fitted values as [name, value]
// pairs (the cache's objects are sorted by key; the summary keeps their order).
json cacheRow(const SummaryRow& r) {
  json j = json(rowToJson(r));
  json fitted = json::array();
  for (auto it = r.fitted.begin(); it != r.fitted.end(); ++it) fitted.push_back({it.key(), it.value()});
  j["fitted"] = fitted;
  return j;
}

}  // namespace

Expected<Summary> buildSummary(const fs::path& batchDir) {
  const fs::path items = batchDir / kItemsDir;
  std::error_code ec;
  if (!fs::is_directory(items, ec)) return notFound(items.string() + ": no items folder (is this a batch's --out?)");
  std::vector<fs::path> dirs;
  for (auto it = fs::directory_iterator(items, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.' || !it->is_directory()) continue;  // temporaries, earlier attempts
    dirs.push_back(it->path());
  }
  std::sort(dirs.begin(), dirs.end());
  // The rows of the last summary, each with the stamp of what it was read from.
  const fs::path cachePath = batchDir / kSummaryRowsFile;
  json cached = json::object();
  if (auto c = readJson(cachePath); c && c->is_object() && c->value("format", "") == kSummaryRowsFormat &&
                                    c->value("version", "") == versionString() && c->contains("rows") &&
                                    (*c)["rows"].is_object())
    cached = std::move((*c)["rows"]);
  json fresh = json::object();
  Summary s;
  for (const auto& d : dirs) {
    const std::string id = d.filename().string();
    auto text = readFile(d / kItemFile, limits::kReportJsonBytes);
    const std::string stamp = text ? rowStamp(d, *text) : std::string();
    std::optional<SummaryRow> row;
    if (!stamp.empty() && cached.contains(id) && cached[id].is_object() && cached[id].value("stamp", "") == stamp &&
        cached[id].contains("row"))
      row = rowFromJson(cached[id]["row"]);
    if (!row) {
      const Expected<json> rj = text ? parseJsonStrict(*text, (d / kItemFile).string()) : Expected<json>(text.status());
      row = rowFor(d, rj);
      row->id = id;
    }
    if (!stamp.empty()) fresh[id] = {{"stamp", stamp}, {"row", cacheRow(*row)}};
    s.rows.push_back(std::move(*row));
    (s.rows.back().status == "ok" ? s.ok : s.failed) += 1;
  }
  // Only a cache: a rebuild without it reads every item's outputs again.
  if (fresh != cached)
    (void)writeFileAtomic(cachePath, json{{"format", kSummaryRowsFormat}, {"version", versionString()}, {"rows", fresh}}
                                         .dump() + "\n");
  return s;
}

ordered_json rowToJson(const SummaryRow& r) {
    return ordered_json{{"id", r.id},
                    {"kind", r.kind},
                    {"rig", r.rig},
                    {"camera", r.camera},
                    {"source", r.source},
                    {"status", r.status},
                    {"failure", r.failure},
                    {"failed_step", r.failedStep},
                    {"message", r.message},
                    {"session_start_ns", r.sessionStartNs},
                    {"frames", r.frames},
                    {"frames_not_ok", r.framesNotOk},
                    {"frames_estimated", r.framesEstimated},
                    {"r_median_px", numJ(r.rMedianPx)},
                    {"r_iqr_px", numJ(r.rIqrPx)},
                    {"l_median_px", numJ(r.lMedianPx)},
                    {"l_iqr_px", numJ(r.lIqrPx)},
                    {"mtf50_median_cy_per_px", numJ(r.mtf50Median)},
                    {"chi2_dof", numJ(r.chi2Dof)},
                    {"named_effect", r.named.empty() ? ordered_json() : ordered_json(r.named)},
                    {"unexplained", r.unexplained},
                    {"fitted", r.fitted},
                    {"r_abs_error_median_px", numJ(r.rErrorMedianPx)},
                    {"l_abs_error_median_px", numJ(r.lErrorMedianPx)},
                    {"r_coverage95", numJ(r.rCoverage)},
                    {"l_coverage95", numJ(r.lCoverage)},
                    {"seconds", numJ(r.seconds)}};
}

ordered_json toJson(const Summary& s) {
  ordered_json rows = ordered_json::array();
  for (const auto& r : s.rows) rows.push_back(rowToJson(r));
  return {{"format", kSummaryFormat}, {"items", s.rows.size()}, {"ok", s.ok}, {"failed", s.failed}, {"rows", rows}};
}

std::string toCsv(const Summary& s) {
  std::ostringstream o;
  o << "id,kind,rig,camera,status,failure,failed_step,message,session_start_ns,frames,frames_not_ok,"
       "frames_estimated,r_median_px,r_iqr_px,l_median_px,l_iqr_px,mtf50_median_cy_per_px,chi2_dof,named_effect,"
       "unexplained,fitted,r_abs_error_median_px,l_abs_error_median_px,r_coverage95,l_coverage95,seconds\n";
  for (const auto& r : s.rows) {
    std::string fitted;
    for (auto it = r.fitted.begin(); it != r.fitted.end(); ++it)
      fitted += (fitted.empty() ? "" : ";") + it.key() + "=" + csvNum(it.value().get<double>());
    o << csvField(r.id) << ',' << r.kind << ',' << csvField(r.rig) << ',' << csvField(r.camera) << ',' << r.status
      << ',' << r.failure << ',' << r.failedStep << ',' << csvField(r.message) << ',' << r.sessionStartNs << ','
      << r.frames << ',' << r.framesNotOk << ',' << r.framesEstimated << ',' << csvNum(r.rMedianPx) << ','
      << csvNum(r.rIqrPx) << ',' << csvNum(r.lMedianPx) << ',' << csvNum(r.lIqrPx) << ',' << csvNum(r.mtf50Median)
      << ',' << csvNum(r.chi2Dof) << ',' << r.named << ',' << (r.unexplained ? "true" : "false") << ','
      << csvField(fitted) << ',' << csvNum(r.rErrorMedianPx) << ',' << csvNum(r.lErrorMedianPx) << ','
      << csvNum(r.rCoverage) << ',' << csvNum(r.lCoverage) << ',' << csvNum(r.seconds) << '\n';
  }
  return o.str();
}

Status writeSummary(const fs::path& batchDir, const Summary& s) {
  BM_RETURN_IF_ERROR(writeFileAtomic(batchDir / "summary.json", toJson(s).dump(1) + "\n"));
  BM_RETURN_IF_ERROR(writeFileAtomic(batchDir / "summary.csv", toCsv(s)));
  std::error_code ec;
  fs::create_directories(batchDir / "report", ec);
  if (ec) return ioError((batchDir / "report").string() + ": cannot create: " + ec.message());
  return writeFileAtomic(batchDir / "report" / "index.html", toHtml(s, batchDir.filename().string()));
}

Trend fitTrend(const std::vector<double>& days, const std::vector<double>& values) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (size_t i = 0; i < days.size() && i < values.size(); ++i) {
    if (!std::isfinite(values[i]) || !std::isfinite(days[i])) continue;
    sx += days[i], sy += values[i], sxx += days[i] * days[i], sxy += days[i] * values[i];
    ++n;
  }
  Trend t;
  t.points = n;
  const double den = n * sxx - sx * sx;
  if (n >= 3 && den > 1e-12) t.perDay = (n * sxy - sx * sy) / den;
  return t;
}

std::vector<size_t> changePoints(const std::vector<double>& days, const std::vector<double>& values, double minStep) {
  std::vector<size_t> idx;
  for (size_t i = 0; i < values.size() && i < days.size(); ++i)
    if (std::isfinite(values[i]) && std::isfinite(days[i])) idx.push_back(i);
  std::vector<size_t> out;
  const size_t n = idx.size();
  if (n < 4) return out;
  // The drift is the median of the successive slopes (robust to the step a
  // change makes, where a least-squares line is not): taken out first.
  std::vector<double> slopes;
  for (size_t k = 1; k < n; ++k) {
    const double dt = days[idx[k]] - days[idx[k - 1]];
    if (dt > 1e-9) slopes.push_back((values[idx[k]] - values[idx[k - 1]]) / dt);
  }
  const double slope = slopes.empty() ? 0.0 : medianOf(slopes);
  std::vector<double> res(n);
  for (size_t k = 0; k < n; ++k) res[k] = values[idx[k]] - slope * (days[idx[k]] - days[idx[0]]);
  // A session's noise from the successive differences (MAD, / sqrt 2 for a difference of two).
  std::vector<double> dev;
  for (size_t k = 1; k < n; ++k) dev.push_back(std::abs(res[k] - res[k - 1]));
  const double sd = 1.4826 * medianOf(dev) / std::sqrt(2.0);
  // The step at k: the mean of the sessions from k on against the mean of those
  // before, up to kWindow of each (a mean peaks at the step; a median is flat
  // for half a window either side of it).
  constexpr size_t kWindow = 5;
  std::vector<double> step(n, 0.0);
  double largest = 0;
  for (size_t k = 1; k < n; ++k) {
    std::vector<double> before(res.begin() + long(k > kWindow ? k - kWindow : 0), res.begin() + long(k));
    std::vector<double> after(res.begin() + long(k), res.begin() + long(std::min(n, k + kWindow)));
    const auto mean = [](const std::vector<double>& v) {
      double t = 0;
      for (double x : v) t += x;
      return t / double(v.size());
    };
    step[k] = std::abs(mean(after) - mean(before));
    largest = std::max(largest, step[k]);
  }
  // A change: a step beyond the noise and minStep, at least a quarter of the
  // largest, and the largest within the window around it (one mark a step).
  const double bound = std::max({4.0 * sd, minStep, 0.25 * largest});
  for (size_t k = 1; k < n; ++k) {
    if (step[k] <= bound) continue;
    bool peak = true;
    for (size_t j = (k > kWindow ? k - kWindow + 1 : 1); j < std::min(n, k + kWindow) && peak; ++j)
      if (j != k && (step[j] > step[k] || (step[j] == step[k] && j < k))) peak = false;
    if (peak) out.push_back(idx[k]);
  }
  return out;
}

}  // namespace blurmatch::batch

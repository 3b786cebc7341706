#include "batch/item.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <fstream>
#include <sstream>

#include "batch/process.h"
#include "batch/sha256.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "config/version.h"
#include "session/session.h"

namespace blurmatch::batch {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int64_t nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string hostName() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof buf - 1) != 0) return "";
  return buf;
}

// A typed field of a JSON object, or an error naming it.
template <typename T>
Status field(const json& j, const char* key, T& out, const std::string& where, bool optional = false) {
  if (!j.contains(key)) return optional ? Status::ok() : invalidArgument(where + ": missing field '" + key + "'");
  try {
    out = j.at(key).get<T>();
  } catch (const std::exception&) {
    return invalidArgument(where + ": field '" + key + "' has the wrong type");
  }
  return Status::ok();
}

std::string lastErrorLine(const std::string& log) {
  std::istringstream in(log);
  std::string line, lastError, last;
  while (std::getline(in, line)) {
    if (line.empty() || line.rfind("== ", 0) == 0) continue;
    last = line;
    if (line.find("error") != std::string::npos) lastError = line;
  }
  std::string out = lastError.empty() ? last : lastError;
  // "blurmatch estimate: error: X" -> "X": the step is named beside it.
  if (const size_t at = out.find(": error: "); at != std::string::npos && out.rfind("blurmatch ", 0) == 0)
    out = out.substr(at + 9);
  return out;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

Status appendText(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::app);
  out << text;
  out.flush();
  if (!out) return ioError(p.string() + ": write failed");
  return Status::ok();
}

// Replaces DIR/items/<id> by `tmp` (a whole attempt): the old folder is moved
// aside first and removed after, so the name always holds one whole attempt.
Status putInPlace(const fs::path& tmp, const fs::path& final) {
  std::error_code ec;
  fs::path old;
  if (fs::exists(final, ec)) {
    old = final.parent_path() / (".old." + final.filename().string() + "." + std::to_string(::getpid()));
    fs::remove_all(old, ec);
    fs::rename(final, old, ec);
    if (ec) return ioError(final.string() + ": cannot move the earlier attempt aside: " + ec.message());
  }
  fs::rename(tmp, final, ec);
  if (ec) return ioError(final.string() + ": cannot rename " + tmp.string() + " into place: " + ec.message());
  if (!old.empty()) fs::remove_all(old, ec);
  return Status::ok();
}

void listOutputs(const fs::path& root, std::vector<ItemRecord::Output>& out) {
  std::error_code ec;
  std::vector<ItemRecord::Output> found;
  for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const std::string rel = fs::relative(it->path(), root, ec).string();
    if (rel == kItemFile || rel == kItemLog) continue;
    found.push_back({rel, int64_t(it->file_size(ec))});
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.path < b.path; });
  out = std::move(found);
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The estimate against the simulator's truth: per frame and in all.
Status writeTruthComparison(const fs::path& dir) {
  BM_ASSIGN_OR_RETURN(std::string estText, readFile(dir / "estimate.json", limits::kReportJsonBytes));
  BM_ASSIGN_OR_RETURN(json est, parseJsonStrict(estText, (dir / "estimate.json").string()));
  BM_ASSIGN_OR_RETURN(std::string truthText, readFile(dir / "session" / "truth.jsonl", limits::kJsonLinesBytes));
  std::map<int64_t, session::TruthRecord> truth;
  std::istringstream lines(truthText);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    ++n;
    if (line.empty()) continue;
    const std::string where = (dir / "session" / "truth.jsonl").string() + " line " + std::to_string(n);
    BM_ASSIGN_OR_RETURN(json j, parseJsonStrict(line, where));
    BM_ASSIGN_OR_RETURN(session::TruthRecord t, session::truthFromJson(j, where));
    truth[t.index] = t;
  }
  json frames = json::array();
  std::vector<double> errR, errL;
  int inR = 0, inL = 0, withR = 0, withL = 0;
  for (const auto& f : est.value("frames", json::array())) {
    const int64_t index = f.value("index", int64_t(-1));
    const auto t = truth.find(index);
    if (t == truth.end() || f.value("status", "") != "ok" || !f.contains("psf")) continue;
    const double r = f["psf"].value("r_px", NAN), l = f["psf"].value("l_px", NAN);
    json fj{{"index", index}, {"r_true_px", t->second.rPx}, {"l_true_px", t->second.lPx}, {"r_px", r}, {"l_px", l},
            {"r_error_px", r - t->second.rPx}, {"l_error_px", l - t->second.lPx}};
    errR.push_back(std::abs(r - t->second.rPx));
    errL.push_back(std::abs(l - t->second.lPx));
    const json iv = f["psf"].value("interval95", json());
    const auto inside = [](const json& range, double v, int& in, int& with, json& out, const char* key) {
      if (!range.is_array() || range.size() != 2 || !range[0].is_number() || !range[1].is_number()) return;
      ++with;
      const bool hit = range[0].get<double>() <= v && v <= range[1].get<double>();
      in += hit;
      out[key] = hit;
    };
    if (iv.is_object()) {
      inside(iv.value("r_px", json()), t->second.rPx, inR, withR, fj, "r_in_interval95");
      inside(iv.value("l_px", json()), t->second.lPx, inL, withL, fj, "l_in_interval95");
    }
    frames.push_back(fj);
  }
  const auto num = [](double v) { return std::isfinite(v) ? json(v) : json(); };
  json out{{"format", "blurmatch.batch-truth/1"},
           {"frames_compared", errR.size()},
           {"frames_in_truth", truth.size()},
           {"r_abs_error_median_px", num(median(errR))},
           {"l_abs_error_median_px", num(median(errL))},
           {"r_coverage95", withR ? json(double(inR) / withR) : json()},
           {"l_coverage95", withL ? json(double(inL) / withL) : json()},
           {"frames", frames}};
  return writeFileAtomic(dir / "truth.json", out.dump(1) + "\n");
}

// What the report needs of a session: when it started, how many frames, how many lost.
json sessionFacts(const fs::path& session) {
  json facts = json::object();
  if (session.empty()) return facts;
  auto text = readFile(session / "frames.jsonl", limits::kJsonLinesBytes);
  if (!text) return facts;
  std::istringstream lines(*text);
  std::string line;
  int64_t frames = 0, notOk = 0, start = 0;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    auto j = parseJsonStrict(line, "frames.jsonl");
    ++frames;
    if (!j || !j->is_object()) {
      ++notOk;
      continue;
    }
    if (j->value("status", "") != "ok") ++notOk;
    if (start == 0) {
      for (const char* key : {"system_timestamp_ns", "timestamp_ns"})
        if (j->contains(key) && (*j)[key].is_number_integer()) {
          start = (*j)[key].get<int64_t>();
          break;
        }
    }
  }
  facts = {{"start_ns", start}, {"frames", frames}, {"frames_not_ok", notOk}};
  return facts;
}

}  // namespace

std::string versionString() { return std::string("blurmatch ") + BLURMATCH_VERSION; }

fs::path itemDir(const fs::path& batchDir, const std::string& id) { return batchDir / kItemsDir / id; }

bool stepTakesThreads(const std::string& step) {
  return step == "simulate" || step == "estimate" || step == "diagnose";
}

int threadsPerItem(int cores, int workers) { return std::max(1, std::max(1, cores) / std::max(1, workers)); }

json toJson(const Item& item) {
  json j{{"id", item.id}, {"kind", item.kind}, {"source", item.source}, {"rig", item.rig}, {"camera", item.camera},
         {"model", item.model}, {"steps", item.steps}, {"args", item.args}, {"jobs", item.jobs},
         {"plugins", item.plugins}};
  if (item.kind == "session") j["session"] = item.session;
  else j["scene_yaml"] = item.sceneYaml;
  return j;
}

json toJson(const Plan& plan) {
  json items = json::array();
  for (const auto& i : plan.items) items.push_back(toJson(i));
  return {{"format", kPlanFormat}, {"manifest", plan.manifest}, {"version", versionString()}, {"items", items}};
}

Expected<Plan> planFromJson(const json& j, const std::string& where) {
  if (!j.is_object() || j.value("format", "") != kPlanFormat)
    return unsupported(where + ": not a batch plan (format " + kPlanFormat + ")");
  Plan plan;
  BM_RETURN_IF_ERROR(field(j, "manifest", plan.manifest, where));
  if (!j.contains("items") || !j["items"].is_array()) return invalidArgument(where + ": missing field 'items'");
  for (size_t k = 0; k < j["items"].size(); ++k) {
    const json& e = j["items"][k];
    const std::string w = where + ": items[" + std::to_string(k) + "]";
    if (!e.is_object()) return invalidArgument(w + ": not an object");
    Item it;
    BM_RETURN_IF_ERROR(field(e, "id", it.id, w));
    BM_RETURN_IF_ERROR(field(e, "kind", it.kind, w));
    BM_RETURN_IF_ERROR(field(e, "source", it.source, w));
    BM_RETURN_IF_ERROR(field(e, "rig", it.rig, w));
    BM_RETURN_IF_ERROR(field(e, "camera", it.camera, w));
    BM_RETURN_IF_ERROR(field(e, "model", it.model, w));
    BM_RETURN_IF_ERROR(field(e, "steps", it.steps, w));
    BM_RETURN_IF_ERROR(field(e, "session", it.session, w, true));
    BM_RETURN_IF_ERROR(field(e, "scene_yaml", it.sceneYaml, w, true));
    if (!e.contains("args") || !e["args"].is_object()) return invalidArgument(w + ": missing field 'args'");
    it.args = e["args"];
    BM_RETURN_IF_ERROR(field(e, "plugins", it.plugins, w, true));
    if (e.contains("jobs")) {
      if (!e["jobs"].is_object()) return invalidArgument(w + ": field 'jobs' is not an object");
      for (const auto& [step, n] : e["jobs"].items())
        if (!n.is_number_integer() || n.get<int64_t>() < 1 || n.get<int64_t>() > 256 || !stepTakesThreads(step))
          return invalidArgument(w + ": jobs." + step + ": a step that takes threads (simulate, estimate, diagnose) "
                                 "and a count from 1 to 256");
      it.jobs = e["jobs"];
    }
    if (it.kind != "session" && it.kind != "scene") return invalidArgument(w + ": kind is session or scene");
    if (it.id.empty() || it.id.find('/') != std::string::npos || it.id[0] == '.')
      return invalidArgument(w + ": bad id '" + it.id + "'");
    plan.items.push_back(std::move(it));
  }
  return plan;
}

Status writePlan(const fs::path& dir, const Plan& plan) {
  return writeFileAtomic(dir / kPlanFile, toJson(plan).dump(1) + "\n");
}

Expected<Plan> readPlan(const fs::path& dir) {
  const fs::path p = dir / kPlanFile;
  BM_ASSIGN_OR_RETURN(std::string text, readFile(p, limits::kReportJsonBytes));
  BM_ASSIGN_OR_RETURN(json j, parseJsonStrict(text, p.string()));
  return planFromJson(j, p.string());
}

namespace {

// A plugin file's SHA-256, read once a process for each (path, size, mtime):
// an item's hash is taken several times a run, and a plugin is megabytes.
Expected<std::string> fileDigest(const fs::path& path) {
  static std::mutex mutex;
  static std::map<std::string, std::pair<std::string, std::string>> cache;  // path -> (size:mtime, digest)
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return notFound(path.string() + ": no such file (a --plugin of the item)");
  const auto size = fs::file_size(path, ec);
  const auto mtime = fs::last_write_time(path, ec).time_since_epoch().count();
  const std::string stamp = std::to_string(size) + ":" + std::to_string(mtime);
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = cache.find(path.string()); it != cache.end() && it->second.first == stamp) return it->second.second;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return ioError(path.string() + ": cannot be read (a --plugin of the item)");
  Sha256 h;
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), std::streamsize(buf.size()));
    if (in.gcount() > 0) h.update(std::string_view(buf.data(), size_t(in.gcount())));
  }
  if (in.bad()) return ioError(path.string() + ": read failed (a --plugin of the item)");
  std::string digest = h.hexDigest();
  std::lock_guard<std::mutex> lock(mutex);
  cache[path.string()] = {stamp, digest};
  return digest;
}

}  // namespace

Expected<std::string> inputsHash(const Item& item) {
  Sha256 h;
  const auto part = [&h](std::string_view name, std::string_view bytes) {
    // Each part framed by its name and length: no two inputs hash alike by moving bytes between parts.
    h.update(name);
    h.update(":" + std::to_string(bytes.size()) + ":");
    h.update(bytes);
  };
  part("version", versionString());
  json def{{"kind", item.kind}, {"steps", item.steps}, {"args", item.args}, {"scene_yaml", item.sceneYaml},
           {"rig", item.rig}, {"camera", item.camera}};
  part("item", def.dump());
  if (item.kind == "session") {
    const fs::path s(item.session);
    BM_ASSIGN_OR_RETURN(std::string sj, readFile(s / "session.json", limits::kSessionJsonBytes));
    part("session.json", sj);
    BM_ASSIGN_OR_RETURN(std::string fj, readFile(s / "frames.jsonl", limits::kJsonLinesBytes));
    part("frames.jsonl", fj);
  }
  if (!item.model.empty()) {
    BM_ASSIGN_OR_RETURN(std::string m, readFile(item.model, limits::kYamlBytes));
    part("model", m);
  }
  // Each plugin by its path (the order they load in) and its file's bytes.
  for (const auto& p : item.plugins) {
    BM_ASSIGN_OR_RETURN(std::string digest, fileDigest(p));
    part("plugin", p + "\n" + digest);
  }
  return h.hexDigest();
}

json toJson(const ItemRecord& r) {
  json outputs = json::array();
  for (const auto& o : r.outputs) outputs.push_back({{"path", o.path}, {"bytes", o.bytes}});
  return {{"format", kItemFormat}, {"id", r.id}, {"status", r.status}, {"failure", r.failure},
          {"failed_step", r.failedStep}, {"exit_code", r.exitCode}, {"message", r.message},
          {"inputs_hash", r.inputsHash}, {"attempt", r.attempt}, {"host", r.host}, {"seconds", r.seconds},
          {"finished_ns", r.finishedNs}, {"steps", r.steps}, {"outputs", outputs}, {"item", r.item},
          {"session_facts", r.sessionFacts}};
}

Expected<ItemRecord> itemRecordFromJson(const json& j, const std::string& where) {
  if (!j.is_object() || j.value("format", "") != kItemFormat)
    return unsupported(where + ": not a batch item record (format " + kItemFormat + ")");
  ItemRecord r;
  BM_RETURN_IF_ERROR(field(j, "id", r.id, where));
  BM_RETURN_IF_ERROR(field(j, "status", r.status, where));
  BM_RETURN_IF_ERROR(field(j, "failure", r.failure, where));
  BM_RETURN_IF_ERROR(field(j, "failed_step", r.failedStep, where));
  BM_RETURN_IF_ERROR(field(j, "exit_code", r.exitCode, where));
  BM_RETURN_IF_ERROR(field(j, "message", r.message, where));
  BM_RETURN_IF_ERROR(field(j, "inputs_hash", r.inputsHash, where));
  BM_RETURN_IF_ERROR(field(j, "attempt", r.attempt, where));
  BM_RETURN_IF_ERROR(field(j, "host", r.host, where));
  BM_RETURN_IF_ERROR(field(j, "seconds", r.seconds, where));
  BM_RETURN_IF_ERROR(field(j, "finished_ns", r.finishedNs, where));
  if (j.contains("steps")) r.steps = j["steps"];
  if (j.contains("item")) r.item = j["item"];
  if (j.contains("session_facts")) r.sessionFacts = j["session_facts"];
  if (r.status != "ok" && r.status != "failed") return invalidArgument(where + ": status is ok or failed");
  if (!j.contains("outputs") || !j["outputs"].is_array()) return invalidArgument(where + ": missing field 'outputs'");
  for (const auto& o : j["outputs"]) {
    ItemRecord::Output out;
    if (!o.is_object()) return invalidArgument(where + ": outputs: not an object");
    BM_RETURN_IF_ERROR(field(o, "path", out.path, where + ": outputs"));
    BM_RETURN_IF_ERROR(field(o, "bytes", out.bytes, where + ": outputs"));
    r.outputs.push_back(out);
  }
  return r;
}

Expected<ItemRecord> readItemRecord(const fs::path& dir) {
  const fs::path p = dir / kItemFile;
  BM_ASSIGN_OR_RETURN(std::string text, readFile(p, limits::kReportJsonBytes));
  BM_ASSIGN_OR_RETURN(json j, parseJsonStrict(text, p.string()));
  return itemRecordFromJson(j, p.string());
}

std::string_view stateName(ItemState s) {
  switch (s) {
    case ItemState::kTodo: return "todo";
    case ItemState::kDone: return "done";
    case ItemState::kFailedOnInput: return "failed_on_input";
    case ItemState::kFailed: return "failed";
  }
  return "?";
}

ItemState itemState(const fs::path& batchDir, const Item& item, const std::string& hash, std::string* why) {
  const auto say = [why](const std::string& s) {
    if (why) *why = s;
  };
  const fs::path dir = itemDir(batchDir, item.id);
  std::error_code ec;
  if (!fs::exists(dir / kItemFile, ec)) {
    say("never run");
    return ItemState::kTodo;
  }
  auto rec = readItemRecord(dir);
  if (!rec) {
    say(rec.status().message());
    return ItemState::kTodo;
  }
  if (rec->inputsHash != hash) {
    say("its inputs changed");
    return ItemState::kTodo;
  }
  if (rec->status != "ok") {
    say(rec->message);
    return rec->failure == "input" ? ItemState::kFailedOnInput : ItemState::kFailed;
  }
  for (const auto& o : rec->outputs) {
    const fs::path p = dir / o.path;
    if (!fs::is_regular_file(p, ec) || int64_t(fs::file_size(p, ec)) != o.bytes) {
      say("output " + o.path + " is missing or changed");
      return ItemState::kTodo;
    }
  }
  say("");
  return ItemState::kDone;
}

Status recordFailure(const fs::path& batchDir, const Item& item, const std::string& hash, const std::string& failure,
                     int exitCode, const std::string& message, const std::string& attempt, const std::string& log) {
  const fs::path items = batchDir / kItemsDir;
  std::error_code ec;
  fs::create_directories(items, ec);
  const fs::path tmp = items / (".tmp." + item.id + "." + std::to_string(::getpid()) + ".f");
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) return ioError(tmp.string() + ": cannot create: " + ec.message());
  ItemRecord r;
  r.id = item.id;
  r.status = "failed";
  r.failure = failure;
  r.exitCode = exitCode;
  r.message = message;
  r.inputsHash = hash;
  r.attempt = attempt;
  r.host = hostName();
  r.finishedNs = nowNs();
  r.item = toJson(item);
  BM_RETURN_IF_ERROR(writeFileAtomic(tmp / kItemLog, log));
  BM_RETURN_IF_ERROR(writeFileAtomic(tmp / kItemFile, toJson(r).dump(1) + "\n"));
  return putInPlace(tmp, itemDir(batchDir, item.id));
}

namespace {

// The item's attempt folder, items/.tmp.ID.PID, fresh: earlier attempts of the
// item that never finished (killed) leave theirs, removed here.
Expected<fs::path> freshAttemptFolder(const fs::path& batchDir, const Item& item) {
  const fs::path items = batchDir / kItemsDir;
  std::error_code ec;
  fs::create_directories(items, ec);
  if (ec) return ioError(items.string() + ": cannot create: " + ec.message());
  const std::string prefix = ".tmp." + item.id + ".";
  for (auto it = fs::directory_iterator(items, ec); !ec && it != fs::directory_iterator(); it.increment(ec))
    if (it->path().filename().string().rfind(prefix, 0) == 0) {
      std::error_code ignored;
      fs::remove_all(it->path(), ignored);
    }
  const fs::path tmp = items / (prefix + std::to_string(::getpid()));
  fs::create_directories(tmp, ec);
  if (ec) return ioError(tmp.string() + ": cannot create: " + ec.message());
  return tmp;
}

// The threads a step is given (--jobs): the item's own for the step, else
// options.threads; 0 for a step that takes none.
int stepThreads(const Item& item, const std::string& step, const RunItemOptions& options) {
  if (!stepTakesThreads(step)) return 0;
  int threads = std::max(1, options.threads);
  if (item.jobs.contains(step) && item.jobs[step].is_number_integer()) threads = item.jobs[step].get<int>();
  return threads;
}

// A verb step's command line, run in the attempt folder `tmp`: the verb on
// the item's session (`simulate` writes the scene and makes the session
// "session"), its outputs, the model, --jobs, the plugins and the item's own
// arguments of the step.
Expected<std::vector<std::string>> stepCommand(const Item& item, const std::string& step, const RunItemOptions& options,
                                               const fs::path& tmp, int threads, std::string& sessionArg) {
  std::vector<std::string> argv = {options.exe.string(), step};
  const bool hasEstimate = std::find(item.steps.begin(), item.steps.end(), "estimate") != item.steps.end();
  if (step == "simulate") {
    BM_RETURN_IF_ERROR(writeFileAtomic(tmp / "scene.yaml", item.sceneYaml));
    argv.insert(argv.end(), {"--scene", "scene.yaml", "--out", "session"});
    sessionArg = "session";
  } else if (step == "estimate") {
    argv.insert(argv.end(), {sessionArg, "--json", "estimate.json"});
    if (!item.model.empty()) argv.insert(argv.end(), {"--model", item.model});
  } else if (step == "diagnose") {
    argv.insert(argv.end(), {sessionArg, "--json", "diagnosis.json"});
  } else if (step == "composite") {
    argv.insert(argv.end(), {sessionArg, "--out", "composite"});
    if (hasEstimate) argv.insert(argv.end(), {"--estimate", "estimate.json"});
    if (!item.model.empty()) argv.insert(argv.end(), {"--model", item.model});
  }
  if (threads > 0) argv.insert(argv.end(), {"--jobs", std::to_string(threads)});
  for (const auto& p : item.plugins) argv.insert(argv.end(), {"--plugin", p});
  if (item.args.contains(step))
    for (const auto& v : item.args[step]) argv.push_back(v.get<std::string>());
  return argv;
}

}  // namespace

Expected<ItemRecord> runItem(const fs::path& batchDir, const Item& item, const RunItemOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  BM_ASSIGN_OR_RETURN(const fs::path tmp, freshAttemptFolder(batchDir, item));
  const fs::path logPath = tmp / kItemLog;

  ItemRecord rec;
  rec.id = item.id;
  rec.status = "ok";
  rec.attempt = options.attempt;
  rec.host = hostName();
  rec.item = toJson(item);
  std::string sessionArg = item.session;
  // The record, written into the attempt folder, which then takes the item's place.
  const auto finish = [&]() -> Expected<ItemRecord> {
    rec.sessionFacts = sessionFacts(sessionArg.empty() ? fs::path() : fs::path(sessionArg).is_absolute()
                                                                          ? fs::path(sessionArg)
                                                                          : tmp / sessionArg);
    listOutputs(tmp, rec.outputs);
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    rec.finishedNs = nowNs();
    BM_RETURN_IF_ERROR(writeFileAtomic(tmp / kItemFile, toJson(rec).dump(1) + "\n"));
    BM_RETURN_IF_ERROR(putInPlace(tmp, itemDir(batchDir, item.id)));
    return rec;
  };
  const auto fail = [&](const std::string& step, const std::string& failure, int code, const std::string& message) {
    rec.status = "failed";
    rec.failedStep = step;
    rec.failure = failure;
    rec.exitCode = code;
    rec.message = message;
    (void)appendText(logPath, "blurmatch batch: item " + item.id + ": " + message + "\n");
    return finish();
  };

  auto hash = inputsHash(item);
  if (!hash) return fail("inputs", "input", hash.status().exitCode(), hash.status().message());
  rec.inputsHash = *hash;

  for (const std::string& step : item.steps) {
    const auto stepStart = std::chrono::steady_clock::now();
    const int threads = stepThreads(item, step, options);
    int code = 0;
    if (step == "truth") {
      (void)appendText(logPath, "== truth: the estimate against session/truth.jsonl\n");
      if (Status s = writeTruthComparison(tmp); !s) {
        (void)appendText(logPath, "blurmatch batch: error: " + s.message() + "\n");
        return fail(step, s.exitCode() == 2 ? "input" : "work", s.exitCode(), s.message());
      }
    } else {
      BM_ASSIGN_OR_RETURN(const std::vector<std::string> argv, stepCommand(item, step, options, tmp, threads, sessionArg));
      std::string line = "==";
      for (size_t k = 1; k < argv.size(); ++k) line += " " + argv[k];
      BM_RETURN_IF_ERROR(appendText(logPath, line + "\n"));
      auto child = spawnChild(argv, logPath, tmp);
      if (!child) return fail(step, "work", 1, child.status().message());
      code = waitChild(*child);
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - stepStart).count();
    json stepRec{{"step", step}, {"exit_code", code}, {"seconds", secs}};
    if (threads > 0) stepRec["jobs"] = threads;
    rec.steps.push_back(stepRec);
    if (code != 0) {
      std::string message = lastErrorLine(readAll(logPath));
      if (code > 128) message = "killed by signal " + std::to_string(code - 128) + (message.empty() ? "" : ": " + message);
      return fail(step, code == 2 ? "input" : "work", code, step + ": " + message);
    }
  }
  return finish();
}

}  // namespace blurmatch::batch

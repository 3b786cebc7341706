#include "batch/manifest.h"

#include <glob.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

#include <yaml-cpp/yaml.h>

#include "batch/sha256.h"
#include "config/config_reader.h"
#include "config/files.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "session/rig_index.h"

namespace blurmatch::batch {
namespace {

using config_detail::MapReader;
using config_detail::ParseLog;

constexpr size_t kMaxItems = 1000000;
// What plan.json may hold: `batch` writes every item into it and reads it back
// (readPlan) within this. The items are counted as they are made, so that a grid
// beyond it is refused at once, not after it has cost the memory of its items.
constexpr size_t kMaxPlanBytes = limits::kReportJsonBytes;

int lineOfNode(const YAML::Node& n) { return n.IsDefined() && n.Mark().line >= 0 ? n.Mark().line + 1 : 0; }

struct PathToken {
  std::string key;   // a mapping key, or "" for an index
  bool all = false;  // [*]
  size_t index = 0;
};

Expected<std::vector<PathToken>> tokenize(std::string_view path) {
  std::vector<PathToken> out;
  size_t i = 0;
  const auto bad = [&](const std::string& why) { return invalidArgument("scene key '" + std::string(path) + "': " + why); };
  if (path.empty()) return bad("empty");
  while (i < path.size()) {
    if (path[i] == '[') {
      const size_t close = path.find(']', i);
      if (close == std::string_view::npos) return bad("'[' without ']'");
      const std::string inner(path.substr(i + 1, close - i - 1));
      PathToken t;
      if (inner == "*") {
        t.all = true;
      } else {
        if (inner.empty() || inner.size() > 9 || inner.find_first_not_of("0123456789") != std::string::npos)
          return bad("an index is a number or *, not '" + inner + "'");
        t.index = std::stoul(inner);
      }
      out.push_back(t);
      i = close + 1;
      if (i < path.size() && path[i] == '.') ++i;
      continue;
    }
    size_t end = path.find_first_of(".[", i);
    if (end == std::string_view::npos) end = path.size();
    if (end == i) return bad("an empty name");
    out.push_back(PathToken{std::string(path.substr(i, end - i))});
    i = end;
    if (i < path.size() && path[i] == '.') {
      ++i;
      if (i == path.size()) return bad("ends with '.'");
    }
  }
  return out;
}

Status setAt(YAML::Node node, const std::vector<PathToken>& tokens, size_t k, const YAML::Node& value,
             const std::string& path) {
  const PathToken& t = tokens[k];
  const bool last = k + 1 == tokens.size();
  if (!t.key.empty()) {
    if (node.IsDefined() && !node.IsNull() && !node.IsMap())
      return invalidArgument("scene key '" + path + "': '" + t.key + "' is under something that is not a mapping");
    if (last) {
      node[t.key] = YAML::Clone(value);
      return Status::ok();
    }
    YAML::Node child = node[t.key];
    return setAt(child, tokens, k + 1, value, path);
  }
  if (!node.IsSequence())
    return invalidArgument("scene key '" + path + "': an index into something that is not a list");
  const size_t n = node.size();
  if (!t.all && t.index >= n)
    return invalidArgument("scene key '" + path + "': index " + std::to_string(t.index) + " beyond the list's " +
                           std::to_string(n) + " entries");
  for (size_t i = t.all ? 0 : t.index; i < (t.all ? n : t.index + 1); ++i) {
    if (last) {
      node[i] = YAML::Clone(value);
    } else {
      YAML::Node child = node[i];
      BM_RETURN_IF_ERROR(setAt(child, tokens, k + 1, value, path));
    }
  }
  return Status::ok();
}

Status setKey(YAML::Node& root, std::string_view path, const YAML::Node& value) {
  BM_ASSIGN_OR_RETURN(auto tokens, tokenize(path));
  if (tokens.front().key.empty()) return invalidArgument("scene key '" + std::string(path) + "': starts with an index");
  return setAt(root, tokens, 0, value, std::string(path));
}

std::string emitYaml(const YAML::Node& node) {
  YAML::Emitter out;
  out << node;
  return std::string(out.c_str()) + "\n";
}

std::string describeValue(const YAML::Node& v) {
  YAML::Emitter out;
  out << YAML::Flow << v;
  return out.c_str();
}

// The options of each step, from the manifest's top level.
struct StepOptions {
  nlohmann::json args = nlohmann::json::object();
  nlohmann::json jobs = nlohmann::json::object();  // step -> threads, where the manifest names them
};

// `STEP: {jobs: N}`: the threads the step's verb runs on in every item (else the engine's count).
void setJobs(const YAML::Node& root, ParseLog& log, StepOptions& o, const char* step, int jobs) {
  if (jobs == 0) return;
  if (jobs < 1 || jobs > 256) {
    const YAML::Node n = root.IsMap() && root[step].IsMap() ? root[step]["jobs"] : YAML::Node();
    log.error(lineOfNode(n), std::string(step) + ".jobs: threads from 1 to 256 (leave it out: the engine gives each "
                             "item max(1, cores / workers), a Slurm task its CPUs)");
    return;
  }
  o.jobs[step] = jobs;
}

void readStepOptions(MapReader& top, StepOptions& o, const YAML::Node& root, ParseLog& log) {
  {
    MapReader r = top.section("estimate");
    std::string psf;
    int directions = 0, jobs = 0;
    r.readString("psf", psf);
    r.readInt("directions", directions);
    r.readInt("jobs", jobs);
    r.finish();
    auto& a = o.args["estimate"] = nlohmann::json::array();
    if (!psf.empty()) a.insert(a.end(), {"--psf", psf});
    if (directions > 0) a.insert(a.end(), {"--directions", std::to_string(directions)});
    setJobs(root, log, o, "estimate", jobs);
  }
  {
    MapReader r = top.section("diagnose");
    std::string effects, motion;
    bool candidates = true, report = false;
    int candidateFrames = -1, jobs = 0;
    r.readInt("jobs", jobs);
    r.readString("effects", effects, true);
    r.readString("motion", motion);
    r.readOnOff("candidates", candidates);
    r.readInt("candidate_frames", candidateFrames);
    r.readOnOff("report", report);
    r.finish();
    auto& a = o.args["diagnose"] = nlohmann::json::array();
    if (!effects.empty()) a.insert(a.end(), {"--effects", effects});
    if (!motion.empty()) a.insert(a.end(), {"--motion", motion});
    if (!candidates) a.push_back("--no-candidates");
    if (candidateFrames >= 0) a.insert(a.end(), {"--candidate-frames", std::to_string(candidateFrames)});
    if (report) a.insert(a.end(), {"--report", "diagnosis"});
    setJobs(root, log, o, "diagnose", jobs);
  }
  {
    MapReader r = top.section("composite");
    std::string object = "twin";
    int samples = 0;
    r.readString("object", object);
    r.readInt("samples", samples);
    r.finish();
    auto& a = o.args["composite"] = nlohmann::json::array({"--object", object, "--cpu"});
    if (samples > 0) a.insert(a.end(), {"--samples", std::to_string(samples)});
  }
  {
    MapReader r = top.section("simulate");
    bool noise = true;
    int jobs = 0;
    r.readOnOff("noise", noise);
    r.readInt("jobs", jobs);
    r.finish();
    auto& a = o.args["simulate"] = nlohmann::json::array();
    if (!noise) a.push_back("--no-noise");
    setJobs(root, log, o, "simulate", jobs);
  }
}

// Steps in stepOrder(), each known, none twice; `scene` items may have truth.
bool checkSteps(const std::vector<std::string>& steps, bool scene, int line, const std::string& where, ParseLog& log) {
  bool ok = true;
  std::set<std::string> seen;
  for (const auto& s : steps) {
    const auto& order = stepOrder();
    if (std::find(order.begin(), order.end(), s) == order.end() || s == "simulate") {
      log.error(line, where + ": unknown step '" + s + "' (estimate, truth, diagnose, composite)");
      ok = false;
    } else if (!seen.insert(s).second) {
      log.error(line, where + ": step '" + s + "' given twice");
      ok = false;
    } else if (s == "truth" && !scene) {
      log.error(line, where + ": step 'truth' needs a simulated scene (its truth.jsonl)");
      ok = false;
    }
  }
  if (seen.count("truth") && !seen.count("estimate")) {
    log.error(line, where + ": step 'truth' needs step 'estimate'");
    ok = false;
  }
  return ok;
}

std::vector<std::string> ordered(const std::vector<std::string>& steps, bool scene) {
  std::vector<std::string> out;
  for (const auto& s : stepOrder())
    if ((s == "simulate" && scene) || std::find(steps.begin(), steps.end(), s) != steps.end()) out.push_back(s);
  return out;
}

nlohmann::json argsFor(const StepOptions& o, const std::vector<std::string>& steps) {
  nlohmann::json a = nlohmann::json::object();
  for (const auto& s : steps)
    if (o.args.contains(s)) a[s] = o.args[s];
  return a;
}

nlohmann::json jobsFor(const StepOptions& o, const std::vector<std::string>& steps) {
  nlohmann::json a = nlohmann::json::object();
  for (const auto& s : steps)
    if (o.jobs.contains(s)) a[s] = o.jobs[s];
  return a;
}

std::vector<std::filesystem::path> globPaths(const std::string& pattern) {
  std::vector<std::filesystem::path> out;
  glob_t g{};
  if (::glob(pattern.c_str(), GLOB_NOCHECK | GLOB_BRACE, nullptr, &g) == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  ::globfree(&g);
  std::sort(out.begin(), out.end());
  return out;
}

// The camera a session says it is ("aravis:DEVICE" -> "DEVICE"), or "".
std::string sessionCamera(const std::filesystem::path& session) {
  auto text = readFile(session / "session.json", limits::kSessionJsonBytes);
  if (!text) return "";
  auto j = parseJsonStrict(*text, (session / "session.json").string());
  if (!j || !j->is_object() || !j->contains("source") || !(*j)["source"].is_string()) return "";
  std::string s = (*j)["source"].get<std::string>();
  if (const size_t colon = s.find(':'); colon != std::string::npos) s = s.substr(colon + 1);
  return s;
}

bool isUtf8(const std::string& text) {
  try {
    (void)nlohmann::json(text).dump();
    return true;
  } catch (const nlohmann::json::type_error&) {
    return false;
  }
}

std::string shortHash(const std::string& text) { return sha256Hex(text).substr(0, 8); }

std::string truncated(std::string s, size_t n) {
  if (s.size() > n) s.resize(n);
  return s;
}

// Reads a manifest's top level, then its models, sessions and scenes, each
// entry into its items; every problem into the log with its line.
class ManifestParser {
 public:
  ManifestParser(const ManifestContext& context, const YAML::Node& root, ParseLog& log)
      : context(context), root_(root), log(log), top_(root, "", log) {
    plan.manifest = context.name;
  }

  Expected<Plan> parse() {
    if (root_.IsDefined() && !root_.IsNull() && !root_.IsMap()) return log.toStatus();
    top_.readStringList("steps", steps);
    readStepOptions(top_, options, root_, log);
    std::vector<std::string> topPlugins;
    top_.readStringList("plugins", topPlugins);
    plugins = resolvePlugins(topPlugins, root_.IsMap() ? root_["plugins"] : YAML::Node(), "plugins");
    (void)top_.section("models");  // read below, rig by rig
    readModels();
    std::vector<MapReader> sessionEntries = top_.sectionList("sessions");
    const YAML::Node sessionNodes = root_.IsMap() ? root_["sessions"] : YAML::Node();
    for (size_t e = 0; e < sessionEntries.size(); ++e) readSessionEntry(sessionEntries[e], sessionNodes[e], e);
    std::vector<MapReader> sceneEntries = top_.sectionList("scenes");
    const YAML::Node sceneNodes = root_.IsMap() ? root_["scenes"] : YAML::Node();
    for (size_t e = 0; e < sceneEntries.size(); ++e) readSceneEntry(sceneEntries[e], sceneNodes[e], e);
    top_.finish();
    BM_RETURN_IF_ERROR(log.toStatus());
    if (plan.items.empty()) return invalidArgument(context.name + ": no items (list sessions: or scenes:)");
    return plan;
  }

 private:
  std::filesystem::path resolve(const std::string& p) const {
    std::filesystem::path path(p);
    return path.is_absolute() ? path : context.baseDir / path;
  }

  // plugins: [FILE.so, ...]: absolute, each a file (else an error at its line);
  // then the plugins given on the command line, for every item.
  std::vector<std::string> resolvePlugins(const std::vector<std::string>& given, const YAML::Node& node,
                                          const std::string& where) {
    std::vector<std::string> out;
    for (size_t i = 0; i < given.size(); ++i) {
      const auto file = resolve(given[i]);
      std::error_code ec;
      if (!std::filesystem::is_regular_file(file, ec))
        log.error(lineOfNode(node.IsSequence() && i < node.size() ? node[i] : node),
                  where + "[" + std::to_string(i) + "]: no such file " + file.string() + " (a plugin, FILE.so)");
      out.push_back(std::filesystem::absolute(file).lexically_normal().string());
    }
    for (const auto& p : context.plugins) {
      std::error_code ec;
      if (!std::filesystem::is_regular_file(p, ec)) log.error(0, "--plugin " + p + ": no such file (a plugin, FILE.so)");
      out.push_back(std::filesystem::absolute(p).lexically_normal().string());
    }
    return out;
  }

  // models: {rig: file}
  void readModels() {
    const YAML::Node m = root_.IsMap() ? root_["models"] : YAML::Node();
    if (m.IsDefined() && !m.IsNull()) {
      if (!m.IsMap()) {
        log.error(lineOfNode(m), "models: expected a mapping of rig: model file");
      } else {
        for (auto it = m.begin(); it != m.end(); ++it) {
          const int line = lineOfNode(it->first);
          if (!it->second.IsScalar()) {
            log.error(line, "models." + it->first.Scalar() + ": expected a file name");
            continue;
          }
          const auto file = resolve(it->second.Scalar());
          std::error_code ec;
          if (!std::filesystem::is_regular_file(file, ec))
            log.error(line, "models." + it->first.Scalar() + ": no such file " + file.string());
          models[it->first.Scalar()] = std::filesystem::absolute(file).lexically_normal().string();
        }
      }
    }
  }

  // Adds an item. After a problem with an item (logged) no more are made: a grid of a
  // million points would log it a million times, and the plan is refused anyway.
  void addItem(Item item, int line) {
    if (full_) return;
    if (plan.items.size() >= kMaxItems) {
      log.error(line, "more than " + std::to_string(kMaxItems) + " items: split the manifest");
      full_ = true;
      return;
    }
    if (auto it = idSource.find(item.id); it != idSource.end()) {
      if (item.kind == "session") return;  // the same session matched twice (two overlapping globs)
      log.error(line, "item id '" + item.id + "' is also " + it->second + ": give the scene entries different names");
      full_ = true;
      return;
    }
    if (auto m = models.find(item.rig); m != models.end() && item.model.empty()) item.model = m->second;
    // plan.json is JSON, UTF-8 text: bytes that are not (in the manifest, or a folder's
    // name that a glob matched) are refused here, not where the plan is written.
    for (const auto& [field, text] : {std::pair<const char*, const std::string*>{"id", &item.id},
                                      {"session", &item.session}, {"scene", &item.sceneYaml}, {"source", &item.source},
                                      {"rig", &item.rig}, {"camera", &item.camera}, {"model", &item.model}}) {
      if (!isUtf8(*text)) {
        log.error(line, std::string("the item's ") + field + " is not UTF-8 text, which plan.json cannot hold: " +
                            nlohmann::json(truncated(*text, 60)).dump(-1, ' ', true, nlohmann::json::error_handler_t::replace));
        full_ = true;
        return;
      }
    }
    // Its text in plan.json: as dumped, each line indented two more (the plan's items list).
    std::string text;
    try {
      text = toJson(item).dump(1);
    } catch (const nlohmann::json::type_error&) {  // what is left: the steps' options (psf:, effects:, object: ...)
      log.error(line, "the item's options (estimate:, diagnose:, composite:, simulate:) are not UTF-8 text, "
                      "which plan.json cannot hold");
      full_ = true;
      return;
    }
    planBytes_ += text.size() + 2 * static_cast<size_t>(std::count(text.begin(), text.end(), '\n')) + 4;
    if (planBytes_ > kMaxPlanBytes) {
      log.error(line, "the items make a plan.json over " + std::to_string(kMaxPlanBytes >> 20) +
                          " MiB, more than `blurmatch batch` reads back (" + std::to_string(plan.items.size()) +
                          " items fit): split the manifest");
      full_ = true;
      return;
    }
    idSource[item.id] = item.source;
    plan.items.push_back(std::move(item));
  }

  // sessions[e]: a folder, a rig folder or a glob, into an item per session.
  void readSessionEntry(MapReader& r, const YAML::Node& node, size_t e) {
    const std::string where = "sessions[" + std::to_string(e) + "]";
    const int line = lineOfNode(node);
    std::string path, rig, model;
    std::vector<std::string> entrySteps = steps;
    std::vector<std::string> entryPluginNames;
    r.readString("path", path);
    r.readString("rig", rig);
    r.readString("model", model);
    r.readStringList("steps", entrySteps);
    r.readStringList("plugins", entryPluginNames);
    r.finish();
    const std::vector<std::string> entryPlugins =
        node.IsMap() && node["plugins"].IsDefined() ? resolvePlugins(entryPluginNames, node["plugins"], where + ".plugins")
                                                   : plugins;
    if (path.empty()) {
      log.error(line, where + ": no path (a session folder, a rig folder or a glob of them)");
      return;
    }
    if (!checkSteps(entrySteps, false, line, where, log)) return;
    std::string modelPath;
    if (!model.empty()) {
      const auto file = resolve(model);
      std::error_code ec;
      if (!std::filesystem::is_regular_file(file, ec)) log.error(line, where + ".model: no such file " + file.string());
      modelPath = std::filesystem::absolute(file).lexically_normal().string();
    }
    const auto matches = globPaths(resolve(path).string());
    bool any = false;
    for (const auto& match : matches) {
      if (full_) return;
      std::error_code ec;
      if (!std::filesystem::exists(match, ec)) continue;
      const std::filesystem::path abs = std::filesystem::absolute(match).lexically_normal();
      const auto clean = abs.has_filename() ? abs : abs.parent_path();
      if (session::isRigIndex(clean)) {
        const auto rigDir = session::rigFolder(clean);
        auto index = session::readRigIndex(rigDir);
        if (!index) {
          log.error(line, where + ": " + index.status().message());
          continue;
        }
        for (const auto& cam : index->cameras) {
          Item item;
          item.kind = "session";
          item.session = (rigDir / cam.session).lexically_normal().string();
          item.rig = rig.empty() ? rigDir.filename().string() : rig;
          item.camera = cam.name;
          item.id = truncated(sanitizeId(rigDir.filename().string() + "." + cam.name), 48) + "-" +
                    shortHash(item.session);
          item.source = context.name + " line " + std::to_string(line) + " (" + rigDir.string() + ", camera " +
                        cam.name + ")";
          item.model = modelPath;
          item.steps = ordered(entrySteps, false);
          item.args = argsFor(options, item.steps);
          item.jobs = jobsFor(options, item.steps);
          item.plugins = entryPlugins;
          addItem(std::move(item), line);
          any = true;
        }
        continue;
      }
      if (!std::filesystem::is_directory(clean, ec)) {
        if (matches.size() == 1) log.error(line, where + ": " + clean.string() + " is not a folder");
        continue;
      }
      if (!std::filesystem::exists(clean / "session.json", ec)) {
        // A glob's match that holds neither is not a session: named when it is the only one.
        if (matches.size() == 1)
          log.error(line, where + ": " + clean.string() + " holds neither session.json nor rig.json");
        continue;
      }
      Item item;
      item.kind = "session";
      item.session = clean.string();
      item.rig = rig.empty() ? clean.parent_path().filename().string() : rig;
      item.camera = sessionCamera(clean);
      if (item.camera.empty()) item.camera = clean.filename().string();
      item.id = truncated(sanitizeId(clean.filename().string()), 48) + "-" + shortHash(item.session);
      item.source = context.name + " line " + std::to_string(line) + " (" + clean.string() + ")";
      item.model = modelPath;
      item.steps = ordered(entrySteps, false);
      item.args = argsFor(options, item.steps);
      item.jobs = jobsFor(options, item.steps);
      item.plugins = entryPlugins;
      addItem(std::move(item), line);
      any = true;
    }
    if (!any && log.ok()) log.error(line, where + ": '" + path + "' matches no session or rig folder");
  }

  // scenes[e]: a scene with its set: keys, into an item per grid point.
  void readSceneEntry(MapReader& r, const YAML::Node& node, size_t e) {
    // An entry that is no mapping is in the log already (MapReader): its set: and grid: are not looked up.
    if (node.IsDefined() && !node.IsNull() && !node.IsMap()) return;
    const std::string where = "scenes[" + std::to_string(e) + "]";
    const int line = lineOfNode(node);
    std::string scene = "default", name, rig = "sim", camera, model;
    std::vector<std::string> entrySteps = steps;
    std::vector<std::string> entryPluginNames;
    r.readStringList("plugins", entryPluginNames);
    r.readString("scene", scene);
    r.readString("name", name);
    r.readString("rig", rig);
    r.readString("camera", camera);
    r.readString("model", model);
    r.readStringList("steps", entrySteps);
    (void)r.section("set");   // read below, key by key
    (void)r.section("grid");
    r.finish();
    const std::vector<std::string> entryPlugins =
        node.IsMap() && node["plugins"].IsDefined() ? resolvePlugins(entryPluginNames, node["plugins"], where + ".plugins")
                                                   : plugins;
    if (!checkSteps(entrySteps, true, line, where, log)) return;
    std::string baseYaml;
    if (scene == "default") {
      baseYaml = context.defaultSceneYaml;
      if (name.empty()) name = "default";
    } else {
      const auto file = resolve(scene);
      auto t = readFile(file, limits::kYamlBytes);
      if (!t) {
        log.error(line, where + ".scene: " + t.status().message());
        return;
      }
      baseYaml = *t;
      if (name.empty()) name = file.stem().string();
    }
    if (sanitizeId(name) != name) {
      log.error(line, where + ".name: '" + name + "' may hold only letters, digits, '.', '-' and '_'");
      return;
    }
    auto base = loadYamlStrict(baseYaml, scene == "default" ? std::string("the default scene") : resolve(scene).string());
    if (!base) {
      log.error(line, where + ".scene: " + base.status().message());
      return;
    }
    std::string modelPath;
    if (!model.empty()) {
      const auto file = resolve(model);
      std::error_code ec;
      if (!std::filesystem::is_regular_file(file, ec)) log.error(line, where + ".model: no such file " + file.string());
      modelPath = std::filesystem::absolute(file).lexically_normal().string();
    }
    bool bad = false;
    YAML::Node baseNode = *base;
    const YAML::Node set = node["set"];
    if (set.IsDefined() && !set.IsNull()) {
      if (!set.IsMap()) {
        log.error(lineOfNode(set), where + ".set: expected a mapping of scene key: value");
        return;
      }
      for (auto it = set.begin(); it != set.end(); ++it)
        if (Status s = setKey(baseNode, it->first.Scalar(), it->second); !s) {
          log.error(lineOfNode(it->first), where + ".set: " + s.message());
          bad = true;
        }
    }
    std::vector<std::pair<std::string, std::vector<YAML::Node>>> axes;
    std::vector<int> axisLines;
    const YAML::Node grid = node["grid"];
    if (grid.IsDefined() && !grid.IsNull()) {
      if (!grid.IsMap()) {
        log.error(lineOfNode(grid), where + ".grid: expected a mapping of scene key: [values]");
        return;
      }
      for (auto it = grid.begin(); it != grid.end(); ++it) {
        const int kline = lineOfNode(it->first);
        if (!it->second.IsSequence() || it->second.size() == 0) {
          log.error(kline, where + ".grid." + it->first.Scalar() + ": expected a non-empty list of values");
          bad = true;
          continue;
        }
        std::vector<YAML::Node> values;
        for (size_t i = 0; i < it->second.size(); ++i) values.push_back(it->second[i]);
        axes.emplace_back(it->first.Scalar(), std::move(values));
        axisLines.push_back(kline);
      }
    }
    if (bad) return;
    size_t points = 1;
    for (const auto& [key, values] : axes) {
      points *= values.size();
      if (points > kMaxItems) break;
    }
    if (points > kMaxItems) {
      log.error(line, where + ".grid: more than " + std::to_string(kMaxItems) + " points");
      return;
    }
    char digits[16];
    for (size_t p = 0; p < points && !full_; ++p) {
      YAML::Node point = YAML::Clone(baseNode);
      std::string label;
      size_t rest = p;
      bool pointBad = false;
      for (size_t a = axes.size(); a-- > 0;) {
        const auto& [key, values] = axes[a];
        const YAML::Node& v = values[rest % values.size()];
        rest /= values.size();
        if (Status s = setKey(point, key, v); !s) {
          log.error(axisLines[a], where + ".grid: " + s.message());
          pointBad = true;
          break;
        }
        label = key + "=" + describeValue(v) + (label.empty() ? "" : ", ") + label;
      }
      if (pointBad) break;
      std::snprintf(digits, sizeof digits, "%03zu", p);
      Item item;
      item.kind = "scene";
      item.id = name + "-" + digits;
      item.sceneYaml = emitYaml(point);
      item.rig = rig;
      item.camera = camera.empty() ? name : camera;
      item.model = modelPath;
      item.source = context.name + " line " + std::to_string(line) + (label.empty() ? "" : " (" + label + ")");
      item.steps = ordered(entrySteps, true);
      item.args = argsFor(options, item.steps);
      item.jobs = jobsFor(options, item.steps);
      item.plugins = entryPlugins;
      const size_t before = planBytes_;
      addItem(std::move(item), line);
      // The grid's points differ only in their values: from the first one's size, a
      // grid far beyond the plan's limit is refused now, not after its last point that fits.
      if (p == 0 && !full_ && points > 1 && (planBytes_ - before) * points / 10 * 9 > kMaxPlanBytes - before) {
        log.error(line, where + ".grid: its " + std::to_string(points) + " points make a plan.json of about " +
                            std::to_string((planBytes_ - before) * points >> 20) + " MiB, over the " +
                            std::to_string(kMaxPlanBytes >> 20) + " MiB that `blurmatch batch` reads back: split the manifest");
        full_ = true;
      }
    }
  }

  const ManifestContext& context;
  const YAML::Node root_;
  ParseLog& log;
  MapReader top_;
  std::vector<std::string> steps = {"estimate"};
  StepOptions options;
  std::vector<std::string> plugins;              // the top level's and the command line's
  std::map<std::string, std::string> models;     // rig -> model file
  Plan plan;
  std::map<std::string, std::string> idSource;  // id -> where it came from
  size_t planBytes_ = 0;                         // the items' text in plan.json so far
  bool full_ = false;                            // no more items: the plan is at its limit, or an item was refused (logged)
};

}  // namespace

std::string sanitizeId(std::string_view text) {
  std::string out;
  for (char c : text) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_') ? c : '_';
  while (!out.empty() && out.front() == '.') out.front() = '_';
  return out.empty() ? std::string("item") : out;
}

Expected<std::string> setSceneKey(std::string_view sceneYaml, std::string_view path, std::string_view valueYaml) {
  BM_ASSIGN_OR_RETURN(YAML::Node root, loadYamlStrict(sceneYaml, "scene"));
  BM_ASSIGN_OR_RETURN(YAML::Node value, loadYamlStrict(valueYaml, "value"));
  BM_RETURN_IF_ERROR(setKey(root, path, value));
  return emitYaml(root);
}

Expected<Plan> parseManifest(std::string_view text, const ManifestContext& context) {
  BM_ASSIGN_OR_RETURN(YAML::Node root, loadYamlStrict(text, context.name));
  ConfigOrigin origin;
  origin.name = context.name;
  ParseLog log(origin);
  return ManifestParser(context, root, log).parse();
}

}  // namespace blurmatch::batch

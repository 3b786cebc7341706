#include "session/rig_index.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>

#include "config/files.h"
#include "config/output_guard.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "session/session.h"

namespace blurmatch::session {

namespace fs = std::filesystem;

std::string rigCameraFolderName(const std::string& deviceId) {
  std::string out = deviceId.empty() ? "camera" : deviceId;
  for (char& c : out)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')) c = '_';
  if (out.size() > 64) out.resize(64);
  if (out.front() == '.') out.front() = '_';  // never hidden, never "." or ".."
  return out;
}

std::string rigOutputPath(const std::string& path, const std::string& camera) {
  if (path.empty()) return path;
  const fs::path p(path);
  if (!p.has_extension()) return (p / camera).string();
  return (p.parent_path() / (p.stem().string() + "." + camera + p.extension().string())).string();
}

bool isRigIndex(const fs::path& path) {
  std::error_code ec;
  if (path.filename() == kRigIndexFile) return fs::is_regular_file(path, ec);
  return fs::is_regular_file(path / kRigIndexFile, ec);
}

fs::path rigFolder(const fs::path& path) {
  if (path.filename() == kRigIndexFile) return path.parent_path().empty() ? fs::path(".") : path.parent_path();
  return path;
}

Status writeRigIndex(const fs::path& rigDir, const RigIndex& index) {
  nlohmann::ordered_json j;
  j["format"] = kRigIndexFormat;
  if (index.incomplete) j["incomplete"] = *index.incomplete;
  j["trigger"] = index.trigger;
  j["cameras"] = nlohmann::ordered_json::array();
  for (const auto& c : index.cameras)
    j["cameras"].push_back({{"name", c.name}, {"device_id", c.deviceId}, {"session", c.session}});
  j["triggers"] = nlohmann::ordered_json::array();
  for (const auto& t : index.triggers) {
    nlohmann::ordered_json frames = nlohmann::ordered_json::array();
    for (const auto& f : t.frames) frames.push_back(f ? nlohmann::ordered_json(*f) : nlohmann::ordered_json());
    j["triggers"].push_back({{"index", t.index}, {"frames", frames}});
  }
  return writeFileAtomic(rigDir / kRigIndexFile, j.dump(1) + "\n");
}

Expected<RigIndex> readRigIndex(const fs::path& rigDir) {
  const fs::path path = rigDir / kRigIndexFile;
  const std::string where = path.string();
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kSessionJsonBytes * 16));
  BM_ASSIGN_OR_RETURN(nlohmann::json j, parseJsonStrict(text, where));
  auto bad = [&](const std::string& what) { return invalidArgument(where + ": " + what); };
  if (!j.is_object()) return bad("expected an object");
  if (!j.contains("format") || j["format"] != kRigIndexFormat)
    return unsupported(where + ": format " + (j.contains("format") ? j["format"].dump() : "missing") +
                       " is not known (this build reads " + kRigIndexFormat + ")");
  RigIndex index;
  if (j.contains("incomplete") && j["incomplete"].is_string()) index.incomplete = j["incomplete"].get<std::string>();
  if (j.contains("trigger") && j["trigger"].is_object()) index.trigger = j["trigger"];
  if (!j.contains("cameras") || !j["cameras"].is_array() || j["cameras"].empty())
    return bad("cameras: expected a list of at least one camera");
  std::map<std::string, size_t> names;  // each camera's name, to its index
  for (size_t i = 0; i < j["cameras"].size(); ++i) {
    const auto& c = j["cameras"][i];
    const std::string at = "cameras[" + std::to_string(i) + "]";
    if (!c.is_object()) return bad(at + ": expected an object");
    for (const char* key : {"name", "device_id", "session"})
      if (!c.contains(key) || !c[key].is_string()) return bad(at + "." + key + ": expected a string");
    RigCamera cam{c["name"].get<std::string>(), c["device_id"].get<std::string>(), c["session"].get<std::string>()};
    // The name becomes part of output file names (est.<name>.json): a safe file name, or refused.
    BM_RETURN_IF_ERROR(output_guard::checkFileName(cam.name, where + " " + at + ".name"));
    if (auto [it, fresh] = names.emplace(cam.name, i); !fresh)
      return bad(at + ".name: the same as cameras[" + std::to_string(it->second) +
                 "].name; each camera's outputs need a name of their own");
    BM_ASSIGN_OR_RETURN(auto inside, resolveInside(rigDir, cam.session, where + " " + at + ".session"));
    (void)inside;
    index.cameras.push_back(std::move(cam));
  }
  if (j.contains("triggers")) {
    if (!j["triggers"].is_array()) return bad("triggers: expected a list");
    for (size_t i = 0; i < j["triggers"].size(); ++i) {
      const auto& t = j["triggers"][i];
      const std::string at = "triggers[" + std::to_string(i) + "]";
      if (!t.is_object() || !t.contains("index") || !t["index"].is_number_integer() || !t.contains("frames") ||
          !t["frames"].is_array() || t["frames"].size() != index.cameras.size())
        return bad(at + ": expected {\"index\": N, \"frames\": [one per camera]}");
      RigTrigger rt;
      rt.index = t["index"].get<int64_t>();
      for (const auto& f : t["frames"]) {
        if (f.is_null()) rt.frames.emplace_back();
        else if (f.is_number_integer()) rt.frames.emplace_back(f.get<int64_t>());
        else return bad(at + ".frames: expected frame indices or null");
      }
      index.triggers.push_back(std::move(rt));
    }
  }
  return index;
}

// The rig's frames by trigger are their lines alone (no image is estimated):
// a colour camera's session is read as any other.
static ReadOptions metadataOnly() {
  ReadOptions options;
  options.colour = true;
  return options;
}

Expected<std::vector<RigTrigger>> tieFramesByTrigger(const fs::path& rigDir, const std::vector<RigCamera>& cameras) {
  std::map<int64_t, RigTrigger> byTrigger;
  for (size_t c = 0; c < cameras.size(); ++c) {
    BM_ASSIGN_OR_RETURN(fs::path dir, resolveInside(rigDir, cameras[c].session, "camera " + cameras[c].name));
    BM_ASSIGN_OR_RETURN(auto reader, SessionReader::open(dir, metadataOnly()));
    for (const auto& f : reader.frames()) {
      if (!f.triggerIndex) continue;
      RigTrigger& t = byTrigger[*f.triggerIndex];
      t.index = *f.triggerIndex;
      t.frames.resize(cameras.size());
      if (f.file) t.frames[c] = f.index;  // a missing line: its trigger got no frame here
    }
  }
  std::vector<RigTrigger> out;
  for (auto& [k, t] : byTrigger) out.push_back(std::move(t));
  return out;
}

Expected<RigCheck> checkRigIndex(const fs::path& rigDir, const RigIndex& index) {
  const size_t n = index.cameras.size();
  std::vector<SessionReader> readers;
  std::vector<std::map<int64_t, const FrameRecord*>> byIndex(n);  // each camera's frames by index
  for (const auto& c : index.cameras) {
    BM_ASSIGN_OR_RETURN(fs::path dir, resolveInside(rigDir, c.session, "camera " + c.name));
    BM_ASSIGN_OR_RETURN(auto reader, SessionReader::open(dir, metadataOnly()));
    readers.push_back(std::move(reader));
  }
  for (size_t c = 0; c < n; ++c)
    for (const auto& f : readers[c].frames()) byIndex[c][f.index] = &f;
  RigCheck out;
  out.okPerCamera.assign(n, 0);
  out.missingPerCamera.assign(n, 0);
  out.triggers = static_cast<int64_t>(index.triggers.size());
  std::vector<double> spreads;
  for (const auto& t : index.triggers) {
    bool all = true;
    std::string why;
    int64_t lo = 0, hi = 0;
    bool stamped = true;
    for (size_t c = 0; c < n; ++c) {
      const FrameRecord* frame = nullptr;
      if (t.frames[c]) {
        auto it = byIndex[c].find(*t.frames[c]);
        if (it != byIndex[c].end()) frame = it->second;
      }
      if (!frame || frame->status != "ok" || frame->triggerIndex != t.index) {
        all = false;
        ++out.missingPerCamera[c];
        why += (why.empty() ? "" : "; ") + index.cameras[c].name + ": " +
               (!t.frames[c] ? std::string("no frame (missing)")
                : !frame      ? "frame " + std::to_string(*t.frames[c]) + " is not in its session"
                              : "frame " + std::to_string(frame->index) + " is " + frame->status);
        stamped = false;
        continue;
      }
      ++out.okPerCamera[c];
      if (!frame->timestampNs) {
        stamped = false;
        continue;
      }
      if (c == 0 || *frame->timestampNs < lo) lo = *frame->timestampNs;
      if (c == 0 || *frame->timestampNs > hi) hi = *frame->timestampNs;
    }
    if (all) ++out.matchedInAll;
    else if (out.problems.size() < 20) out.problems.push_back("trigger " + std::to_string(t.index) + ": " + why);
    if (all && stamped) spreads.push_back((hi - lo) / 1e3);
  }
  out.spreadFrames = static_cast<int64_t>(spreads.size());
  if (!spreads.empty()) {
    std::sort(spreads.begin(), spreads.end());
    out.spreadMedianUs = spreads[spreads.size() / 2];
    out.spreadMaxUs = spreads.back();
  }
  return out;
}

}  // namespace blurmatch::session

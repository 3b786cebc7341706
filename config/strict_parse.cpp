#include "config/strict_parse.h"

#include <algorithm>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include "config/limits.h"

namespace blurmatch {

using nlohmann::json;

namespace {

// nlohmann's what() without its "[json.exception.parse_error.101] " prefix.
std::string withoutPrefix(const std::exception& e) {
  std::string text = e.what();
  if (!text.empty() && text.front() == '[') {
    size_t close = text.find("] ");
    if (close != std::string::npos) text = text.substr(close + 2);
  }
  return text;
}

// Thrown from the parser callback to stop it; caught below.
struct JsonRefusal {
  std::string message;
};

struct JsonWalk {
  struct Level {
    bool object = false;
    std::set<std::string> keys;
    std::string key;  // the object's current key
  };
  std::vector<Level> levels;

  std::string keyPath() const {
    std::string path;
    for (const Level& l : levels)
      if (l.object && !l.key.empty()) path += (path.empty() ? "" : ".") + l.key;
    return path;
  }
};

}  // namespace

Expected<json> parseJsonStrict(std::string_view text, const std::string& where) {
  JsonWalk walk;
  auto callback = [&walk](int /*depth*/, json::parse_event_t event, json& parsed) -> bool {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        if (static_cast<int>(walk.levels.size()) >= limits::kMaxNesting)
          throw JsonRefusal{"nested deeper than " + std::to_string(limits::kMaxNesting) + " levels"};
        walk.levels.push_back({event == json::parse_event_t::object_start, {}, {}});
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!walk.levels.empty()) walk.levels.pop_back();
        break;
      case json::parse_event_t::key: {
        if (walk.levels.empty()) break;
        JsonWalk::Level& level = walk.levels.back();
        std::string key = parsed.get<std::string>();
        level.key = key;
        if (!level.keys.insert(key).second)
          throw JsonRefusal{"key \"" + walk.keyPath() + "\" appears twice in one object"};
        break;
      }
      case json::parse_event_t::value:
        break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), callback);
  } catch (const JsonRefusal& r) {
    return invalidArgument(where + ": " + r.message);
  } catch (const json::out_of_range& e) {
    // 406: a number beyond a double's range ("number overflow parsing '1e400'").
    std::string message = withoutPrefix(e);
    std::string number;
    if (size_t q = message.find('\''); q != std::string::npos) {
      size_t q2 = message.find('\'', q + 1);
      if (q2 != std::string::npos) number = message.substr(q + 1, q2 - q - 1);
    }
    std::string field = walk.keyPath();
    return invalidArgument(where + ": " + (field.empty() ? "" : field + ": ") + "the number " +
                           (number.empty() ? message : number) + " is outside a double's range");
  } catch (const json::exception& e) {
    return invalidArgument(where + ": not JSON: " + withoutPrefix(e));
  } catch (const std::bad_alloc&) {
    return invalidArgument(where + ": too large to parse in memory");
  }
}

namespace {

struct YamlRefusal {
  int line = 0;  // 1-based, 0 unknown
  std::string message;
};

// Walks the parser's events without building nodes: counts each node with its
// aliases expanded, the nesting, the keys of each mapping and the documents.
class YamlChecker : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents_ > 1)
      throw YamlRefusal{mark.line + 1, "a second YAML document (after ---): a file holds exactly one"};
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t anchor) override { leaf(mark, anchor, "~"); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    // An alias inside the node its anchor names makes a cycle: endless to walk.
    for (const Level& l : levels_)
      if (l.anchor && l.anchor == anchor)
        throw YamlRefusal{mark.line + 1, "an alias (*name) inside the node its anchor (&name) names: a cycle"};
    auto it = anchorSize_.find(anchor);
    int64_t size = it == anchorSize_.end() ? 1 : it->second;
    // What aliases bring in has its own, smaller budget: no configuration needs
    // many, and a million nodes of them take seconds to build (fuzz_scene found it).
    aliasNodes_ = std::min<int64_t>(aliasNodes_ + size, limits::kMaxYamlAliasNodes + 1);
    if (aliasNodes_ > limits::kMaxYamlAliasNodes)
      throw YamlRefusal{mark.line + 1, "its aliases (*name) expand to more than " +
                                           std::to_string(limits::kMaxYamlAliasNodes) +
                                           " nodes; refused before they are expanded"};
    child(mark, size, nullptr);
  }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor, const std::string& value) override {
    leaf(mark, anchor, value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor,
                       YAML::EmitterStyle::value) override {
    open(mark, anchor, false);
  }
  void OnSequenceEnd() override { close(); }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t anchor, YAML::EmitterStyle::value) override {
    open(mark, anchor, true);
  }
  void OnMapEnd() override { close(); }

 private:
  struct Level {
    bool map = false;
    YAML::anchor_t anchor = 0;
    int64_t size = 1;  // nodes beneath, itself included, aliases expanded
    int64_t children = 0;
    std::map<std::string, int> keys;  // key -> line
  };

  void leaf(const YAML::Mark& mark, YAML::anchor_t anchor, const std::string& value) {
    if (anchor) anchorSize_[anchor] = 1;
    child(mark, 1, &value);
  }
  // Adds a child of `size` nodes to the open container (a key if it is at an even place in a map).
  void child(const YAML::Mark& mark, int64_t size, const std::string* scalar) {
    total_ = std::min<int64_t>(total_ + size, limits::kMaxYamlNodes + 1);
    if (total_ > limits::kMaxYamlNodes)
      throw YamlRefusal{mark.line + 1, "expands to more than " + std::to_string(limits::kMaxYamlNodes) +
                                           " nodes (aliases: *name); refused before it is expanded"};
    if (levels_.empty()) return;
    Level& level = levels_.back();
    if (level.map && level.children % 2 == 0 && scalar) {
      auto [it, inserted] = level.keys.emplace(*scalar, mark.line + 1);
      if (!inserted)
        throw YamlRefusal{mark.line + 1, "key \"" + *scalar + "\" appears twice in one mapping (first at line " +
                                             std::to_string(it->second) + ")"};
    }
    level.children++;
    level.size = std::min<int64_t>(level.size + size, limits::kMaxYamlNodes + 1);
  }
  void open(const YAML::Mark& mark, YAML::anchor_t anchor, bool map) {
    if (static_cast<int>(levels_.size()) >= limits::kMaxNesting)
      throw YamlRefusal{mark.line + 1, "nested deeper than " + std::to_string(limits::kMaxNesting) + " levels"};
    // The container counts as a child of its parent now (a key when it is one),
    // and its size is added to the parent when it closes.
    if (!levels_.empty()) {
      Level& parent = levels_.back();
      parent.children++;
    }
    total_ = std::min<int64_t>(total_ + 1, limits::kMaxYamlNodes + 1);
    Level level;
    level.map = map;
    level.anchor = anchor;
    levels_.push_back(std::move(level));
  }
  void close() {
    if (levels_.empty()) return;
    Level done = std::move(levels_.back());
    levels_.pop_back();
    if (done.anchor) anchorSize_[done.anchor] = done.size;
    if (!levels_.empty()) levels_.back().size = std::min<int64_t>(levels_.back().size + done.size, limits::kMaxYamlNodes + 1);
  }

  std::vector<Level> levels_;
  std::map<YAML::anchor_t, int64_t> anchorSize_;
  int64_t total_ = 0;       // nodes so far, aliases expanded
  int64_t aliasNodes_ = 0;  // of those, the nodes aliases brought in
  int documents_ = 0;
};

std::string lineText(const std::string& where, int line) {
  return line > 0 ? where + " line " + std::to_string(line) : where;
}

}  // namespace

Status checkYamlText(std::string_view text, const std::string& where) {
  std::istringstream in{std::string(text)};
  YamlChecker checker;
  try {
    YAML::Parser parser(in);
    while (parser.HandleNextDocument(checker)) {
    }
  } catch (const YamlRefusal& r) {
    return invalidArgument(lineText(where, r.line) + ": " + r.message);
  } catch (const YAML::Exception& e) {
    return invalidArgument(lineText(where, e.mark.line >= 0 ? e.mark.line + 1 : 0) + ": YAML syntax error: " + e.msg);
  } catch (const std::bad_alloc&) {
    return invalidArgument(where + ": too large to parse in memory");
  }
  return Status::ok();
}

Expected<YAML::Node> loadYamlStrict(std::string_view text, const std::string& where) {
  BM_RETURN_IF_ERROR(checkYamlText(text, where));
  try {
    return YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    return invalidArgument(lineText(where, e.mark.line >= 0 ? e.mark.line + 1 : 0) + ": YAML syntax error: " + e.msg);
  }
}

}  // namespace blurmatch

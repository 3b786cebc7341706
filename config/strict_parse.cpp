#include "config/strict_parse.h"

#include <algorithm>
#include <map>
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

// Builds the DOM from nlohmann's SAX events, in time linear in the text:
// nlohmann's own callback parser scans a container's every element each time a
// child object ends (quadratic in `[{}, {}, ...]`), and its DOM parser checks
// nothing. Refuses a key given twice (found in the object being built: no set
// of keys beside it), nesting deeper than limits::kMaxNesting, a number beyond a
// double, and a DOM larger than its budget (the memory it takes, counted as it
// is built: see JsonBudget).
class StrictDom final : public nlohmann::json_sax<json> {
 public:
  explicit StrictDom(JsonBudget* budget) : budget_(budget) {}

  json root;
  bool refused = false;
  std::string message;  // why it was refused, without `where`

  bool null() override { return place(json(nullptr)); }
  bool boolean(bool v) override { return place(json(v)); }
  bool number_integer(number_integer_t v) override { return place(json(v)); }
  bool number_unsigned(number_unsigned_t v) override { return place(json(v)); }
  bool number_float(number_float_t v, const string_t&) override { return place(json(v)); }
  bool string(string_t& v) override {
    if (!charge(kStringBytes + keyBytes(v.size()))) return false;
    return place(json(std::move(v)));
  }
  bool binary(binary_t&) override { return refuse("binary values are not JSON"); }
  bool start_object(std::size_t) override { return open(json::object(), kObjectBytes); }
  bool start_array(std::size_t) override { return open(json::array(), kArrayBytes); }
  bool end_object() override { return close(); }
  bool end_array() override {
    // What the vector's doubling left over is given back (the DOM keeps what it
    // holds), where the budget has room for the copy that takes.
    auto& array = stack_.back().container->get_ref<json::array_t&>();
    const int64_t capacity = static_cast<int64_t>(array.capacity()), size = static_cast<int64_t>(array.size());
    if (capacity > size && (!budget_ || budget_->take(size * kValueBytes))) {
      array.shrink_to_fit();
      if (budget_) budget_->give(capacity * kValueBytes);
    }
    return close();
  }
  bool key(string_t& k) override {
    Open& top = stack_.back();
    auto& object = top.container->get_ref<json::object_t&>();
    auto it = object.find(k);
    if (it != object.end()) {
      top.key = &it->first;
      return refuse("key \"" + keyPath() + "\" appears twice in one object");
    }
    if (!charge(kMemberBytes + keyBytes(k.size()))) return false;
    it = object.emplace(std::move(k), nullptr).first;
    top.key = &it->first;
    slot_ = &it->second;
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) override {
    if (e.id == 406) {
      // A number beyond a double's range ("number overflow parsing '1e400'").
      std::string text = withoutPrefix(e);
      std::string number;
      if (size_t q = text.find('\''); q != std::string::npos) {
        size_t q2 = text.find('\'', q + 1);
        if (q2 != std::string::npos) number = text.substr(q + 1, q2 - q - 1);
      }
      std::string field = keyPath();
      message = (field.empty() ? "" : field + ": ") + "the number " + (number.empty() ? text : number) +
                " is outside a double's range";
    } else {
      message = "not JSON: " + withoutPrefix(e);
    }
    refused = true;
    return false;
  }

  // Bytes of memory nlohmann's DOM takes (64-bit glibc: each allocation rounded
  // up to 16 bytes with 8 of its own): a value's 16 bytes where it is held (an
  // array's vector holds them for its capacity while it grows), an
  // array's vector (24), an object's std::map (48) and a string's std::string
  // (32) on the heap, a member's map node (its links and its key: 80, with its
  // value's 16 96), and a string's or a key's characters beyond the 15 that fit
  // inside it.
  static constexpr int64_t kValueBytes = 16;
  static constexpr int64_t kArrayBytes = 32;
  static constexpr int64_t kObjectBytes = 64;
  static constexpr int64_t kStringBytes = 48;
  static constexpr int64_t kMemberBytes = 80;
  static int64_t keyBytes(size_t size) { return size <= 15 ? 0 : int64_t((size + 1 + 8 + 15) / 16 * 16); }

 private:
  struct Open {
    json* container = nullptr;
    const std::string* key = nullptr;  // an object's current key
  };

  bool refuse(std::string why) {
    refused = true;
    message = std::move(why);
    return false;
  }
  bool charge(int64_t bytes) {
    if (!budget_) return true;
    if (budget_->take(bytes)) return true;
    return refuse(budget_->refusal());
  }
  // Puts a value where the parser is: the root, the open array's end or the open
  // object's member. Returns where it went.
  // Puts a value where the parser is: the root, the open array's end or the open
  // object's member. Returns where it went, or nullptr when the budget has no room
  // for its place: the root's or a member's 16 bytes, or in an array, the vector's
  // growth (libstdc++ doubles it: the new buffer is counted while the old one is
  // still held, so the count is the peak, and the old one is given back after).
  json* put(json&& value) {
    if (stack_.empty()) {
      if (!charge(kValueBytes)) return nullptr;
      root = std::move(value);
      return &root;
    }
    json& top = *stack_.back().container;
    if (top.is_array()) {
      auto& array = top.get_ref<json::array_t&>();
      const int64_t capacity = static_cast<int64_t>(array.capacity());
      if (array.size() == array.capacity()) {
        const int64_t grown = std::max<int64_t>(1, 2 * capacity);
        if (!charge(grown * kValueBytes)) return nullptr;
        array.reserve(static_cast<size_t>(grown));
        if (budget_) budget_->give(capacity * kValueBytes);
      }
      array.push_back(std::move(value));
      return &array.back();
    }
    if (!charge(kValueBytes)) return nullptr;
    *slot_ = std::move(value);
    return slot_;
  }
  bool place(json&& value) { return put(std::move(value)) != nullptr; }
  bool open(json&& empty, int64_t bytes) {
    if (static_cast<int>(stack_.size()) >= limits::kMaxNesting)
      return refuse("nested deeper than " + std::to_string(limits::kMaxNesting) + " levels");
    if (!charge(bytes)) return false;
    json* where = put(std::move(empty));
    if (!where) return false;
    stack_.push_back({where, nullptr});
    return true;
  }
  bool close() {
    stack_.pop_back();
    return true;
  }
  std::string keyPath() const {
    std::string path;
    for (const Open& o : stack_)
      if (o.key && !o.key->empty()) path += (path.empty() ? "" : ".") + *o.key;
    return path;
  }

  JsonBudget* budget_;
  std::vector<Open> stack_;
  json* slot_ = nullptr;  // the member the open object's next value fills
};

}  // namespace

int64_t jsonMemoryBytes(const json& value) {
  int64_t bytes = StrictDom::kValueBytes;
  switch (value.type()) {
    case json::value_t::string:
      bytes += StrictDom::kStringBytes + StrictDom::keyBytes(value.get_ref<const std::string&>().size());
      break;
    case json::value_t::array:
      bytes += StrictDom::kArrayBytes;
      for (const json& element : value) bytes += jsonMemoryBytes(element);
      break;
    case json::value_t::object:
      bytes += StrictDom::kObjectBytes;
      for (auto it = value.begin(); it != value.end(); ++it)
        bytes += StrictDom::kMemberBytes + StrictDom::keyBytes(it.key().size()) + jsonMemoryBytes(it.value());
      break;
    default:
      break;
  }
  return bytes;
}

JsonBudget JsonBudget::forText(size_t textBytes) {
  return JsonBudget(static_cast<int64_t>(textBytes) * limits::kJsonMemoryPerByte + limits::kJsonMemoryFloorBytes);
}

void JsonBudget::give(int64_t bytes) { left_ = std::min(total_, left_ + bytes); }

bool JsonBudget::take(int64_t bytes) {
  if (bytes > left_) return false;
  left_ -= bytes;
  return true;
}

std::string JsonBudget::refusal() const {
  return "its JSON values would take more than " + std::to_string(total_ >> 20) +
         " MiB of memory (at most " + std::to_string(limits::kJsonMemoryPerByte) +
         " bytes a byte of the file, and " + std::to_string(limits::kJsonMemoryFloorBytes >> 20) +
         " MiB more: docs/input-limits.md); refused before they are all read";
}

Expected<json> parseJsonStrict(std::string_view text, const std::string& where, JsonBudget* budget) {
  if (text.substr(0, 2) == "\xFE\xFF" || text.substr(0, 2) == "\xFF\xFE")
    return invalidArgument(where + ": UTF-16 text; blurmatch reads JSON as UTF-8 (convert it: iconv -f UTF-16 -t UTF-8)");
  JsonBudget own = JsonBudget::forText(text.size());
  StrictDom dom(budget ? budget : &own);
  try {
    const bool ok = json::sax_parse(text.data(), text.data() + text.size(), &dom);
    if (!ok || dom.refused)
      return invalidArgument(where + ": " + (dom.message.empty() ? "not JSON" : dom.message));
  } catch (const json::exception& e) {
    return invalidArgument(where + ": not JSON: " + withoutPrefix(e));
  } catch (const std::bad_alloc&) {
    return invalidArgument(where + ": too large to parse in memory");
  }
  return std::move(dom.root);
}

Expected<json> parseJsonStrict(std::string_view text, const std::string& where) {
  return parseJsonStrict(text, where, nullptr);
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

namespace {

// yaml-cpp reads UTF-16 and UTF-32 (by their byte order mark, or by the zero
// bytes of ASCII in them), but takes only LF and CR LF for line breaks: a file
// of CR line ends becomes one line, its breaks part of the values. Text that is
// not UTF-8 is refused, and YAML's every line break (LF, CR LF, CR) made LF.
Status refuseWideText(std::string_view text, const std::string& where) {
  const bool wide = text.substr(0, 2) == "\xFE\xFF" || text.substr(0, 2) == "\xFF\xFE" ||
                    (text.size() >= 2 && (text[0] == '\0' || text[1] == '\0'));
  if (wide)
    return invalidArgument(where + ": UTF-16 or UTF-32 text; blurmatch reads UTF-8 (convert it: iconv -f UTF-16 -t UTF-8)");
  return Status::ok();
}

Status checkLfYaml(const std::string& text, const std::string& where) {
  std::istringstream in{text};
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

}  // namespace

std::string withLfLineEnds(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c != '\r') {
      out.push_back(c);
    } else {
      out.push_back('\n');
      if (i + 1 < text.size() && text[i + 1] == '\n') ++i;
    }
  }
  return out;
}

Status checkYamlText(std::string_view text, const std::string& where) {
  BM_RETURN_IF_ERROR(refuseWideText(text, where));
  return checkLfYaml(withLfLineEnds(text), where);
}

Expected<YAML::Node> loadYamlStrict(std::string_view text, const std::string& where) {
  BM_RETURN_IF_ERROR(refuseWideText(text, where));
  const std::string lf = withLfLineEnds(text);
  BM_RETURN_IF_ERROR(checkLfYaml(lf, where));
  try {
    return YAML::Load(lf);
  } catch (const YAML::Exception& e) {
    return invalidArgument(lineText(where, e.mark.line >= 0 ? e.mark.line + 1 : 0) + ": YAML syntax error: " + e.msg);
  } catch (const std::bad_alloc&) {
    return invalidArgument(where + ": too large to parse in memory");
  }
}

}  // namespace blurmatch

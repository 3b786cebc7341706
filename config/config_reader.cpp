#include "config/config_reader.h"

#include "config/strict_parse.h"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "config/config_text.h"

namespace blurmatch::config_detail {
namespace {

int lineOf(const YAML::Node& node) {
  const YAML::Mark m = node.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

std::string_view kindOf(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Sequence: return "a sequence";
    case YAML::NodeType::Null: return "nothing (null)";
    case YAML::NodeType::Scalar: return "a scalar";
    default: return "an undefined value";
  }
}

// What a value was, for "expected ..., got <this>".
std::string describe(const YAML::Node& node) {
  if (node.IsScalar()) return node.Tag() == "!" ? "the string " + quoteYaml(node.Scalar()) : node.Scalar();
  return std::string(kindOf(node));
}

// A plain (unquoted) scalar's text, or nothing.
std::optional<std::string> plainScalar(const YAML::Node& node) {
  if (!node.IsScalar() || node.Tag() == "!") return std::nullopt;
  return node.Scalar();
}

std::optional<long long> parseInteger(const std::string& text) {
  std::string_view s = text;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  long long v = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::optional<double> parseReal(const std::string& text) {
  std::string_view s = text;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

void ParseLog::error(int line, const std::string& message) {
  std::string where = origin_.name;
  if (line > 0) where += " line " + std::to_string(line);
  errors_.emplace_back(line, where + ": " + message);
}

Status ParseLog::toStatus() const {
  if (errors_.empty()) return Status::ok();
  auto sorted = errors_;
  std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::string all;
  for (size_t i = 0; i < sorted.size(); ++i) {
    if (i) all += "\n";
    all += sorted[i].second;
  }
  return invalidArgument(all);
}

MapReader::MapReader(const YAML::Node& node, std::string prefix, ParseLog& log)
    : prefix_(std::move(prefix)), log_(log) {
  if (!node.IsDefined() || node.IsNull()) return;
  if (!node.IsMap()) {
    std::string what = prefix_.empty() ? std::string("the top level") : prefix_.substr(0, prefix_.size() - 1);
    log_.error(lineOf(node), what + ": expected a mapping of keys, got " + describe(node));
    return;
  }
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node keyNode = it->first;  // a copy: `it->` yields a temporary
    Entry e;
    e.line = lineOf(keyNode);
    e.value = it->second;
    if (!keyNode.IsScalar()) {
      log_.error(e.line, "a key under " + (prefix_.empty() ? std::string("the top level") : prefix_) +
                             " is " + std::string(kindOf(keyNode)) + ", not a name");
      continue;
    }
    e.key = keyNode.Scalar();
    bool duplicate = false;
    for (const auto& other : entries_) {
      if (other.key == e.key) {
        log_.error(e.line, "duplicate key " + path(e.key) + " (first at line " + std::to_string(other.line) + ")");
        duplicate = true;
      }
    }
    if (!duplicate) entries_.push_back(std::move(e));
  }
}

const MapReader::Entry* MapReader::find(std::string_view key) {
  known_.emplace_back(key);
  for (auto& e : entries_) {
    if (e.key == key) {
      e.used = true;
      log_.recordLine(path(key), e.line);
      return &e;
    }
  }
  return nullptr;
}

void MapReader::typeError(const Entry& e, std::string_view expected) {
  log_.error(lineOf(e.value) > 0 ? lineOf(e.value) : e.line,
             path(e.key) + ": expected " + std::string(expected) + ", got " + describe(e.value));
}

void MapReader::readInt(std::string_view key, int& out) {
  const Entry* e = find(key);
  if (!e) return;
  auto text = plainScalar(e->value);
  auto v = text ? parseInteger(*text) : std::nullopt;
  if (!v || *v < INT32_MIN || *v > INT32_MAX) return typeError(*e, "an integer");
  out = static_cast<int>(*v);
}

void MapReader::readDouble(std::string_view key, double& out) {
  const Entry* e = find(key);
  if (!e) return;
  auto text = plainScalar(e->value);
  auto v = text ? parseReal(*text) : std::nullopt;
  if (!v) return typeError(*e, "a number");
  out = *v;
}

void MapReader::readString(std::string_view key, std::string& out, bool allowNull) {
  const Entry* e = find(key);
  if (!e) return;
  if (allowNull && e->value.IsNull()) {
    out.clear();
    return;
  }
  if (!e->value.IsScalar()) return typeError(*e, allowNull ? "a string or ~" : "a string");
  out = e->value.Scalar();
}

void MapReader::readOptionalInt(std::string_view key, std::optional<int>& out) {
  const Entry* e = find(key);
  if (!e) return;
  if (e->value.IsNull()) {
    out.reset();
    return;
  }
  auto text = plainScalar(e->value);
  auto v = text ? parseInteger(*text) : std::nullopt;
  if (!v || *v < INT32_MIN || *v > INT32_MAX) return typeError(*e, "an integer or ~ for none");
  out = static_cast<int>(*v);
}

void MapReader::readStringList(std::string_view key, std::vector<std::string>& out) {
  const Entry* e = find(key);
  if (!e) return;
  if (e->value.IsNull()) {
    out.clear();
    return;
  }
  if (!e->value.IsSequence()) return typeError(*e, "a list such as [a, b]");
  std::vector<std::string> items;
  bool ok = true;
  for (size_t i = 0; i < e->value.size(); ++i) {
    const YAML::Node item = e->value[i];
    if (!item.IsScalar()) {
      log_.error(lineOf(item), path(key) + "[" + std::to_string(i) + "]: expected a name, got " + describe(item));
      ok = false;
      continue;
    }
    items.push_back(item.Scalar());
  }
  if (ok) out = std::move(items);
}

bool MapReader::readEnumText(std::string_view key, const std::vector<std::string>& allowed, std::string& out) {
  const Entry* e = find(key);
  if (!e) return false;
  if (!e->value.IsScalar()) {
    typeError(*e, "one of " + joinNames(allowed));
    return false;
  }
  const std::string& text = e->value.Scalar();
  for (const auto& a : allowed) {
    if (a == text) {
      out = text;
      return true;
    }
  }
  std::string message = path(key) + ": " + quoteYaml(text) + " is not one of " + joinNames(allowed);
  if (auto near = closestMatch(text, allowed)) message += " (did you mean " + *near + "?)";
  log_.error(lineOf(e->value) > 0 ? lineOf(e->value) : e->line, message);
  return false;
}

void MapReader::readOnOff(std::string_view key, bool& out) {
  static constexpr EnumName<bool> kNames[] = {{true, "on"}, {false, "off"}};
  readEnum<bool>(key, out, kNames);
}

MapReader MapReader::section(std::string_view key) {
  const Entry* e = find(key);
  if (!e) return MapReader(YAML::Node(), path(key) + ".", log_);
  return MapReader(e->value, path(key) + ".", log_);
}

std::vector<MapReader> MapReader::sectionList(std::string_view key) {
  std::vector<MapReader> out;
  const Entry* e = find(key);
  if (!e || e->value.IsNull()) return out;
  if (!e->value.IsSequence()) {
    typeError(*e, "a list of mappings (- device_id: ...)");
    return out;
  }
  for (size_t i = 0; i < e->value.size(); ++i)
    out.emplace_back(e->value[i], path(key) + "[" + std::to_string(i) + "].", log_);
  return out;
}

void MapReader::finish() {
  for (const auto& e : entries_) {
    if (e.used) continue;
    std::string message = "unknown key " + path(e.key);
    if (auto near = closestMatch(e.key, known_)) message += " (did you mean " + *near + "?)";
    log_.error(e.line, message);
  }
}

Expected<YAML::Node> parseYamlText(std::string_view text, std::string_view name) {
  return loadYamlStrict(text, std::string(name));
}

}  // namespace blurmatch::config_detail

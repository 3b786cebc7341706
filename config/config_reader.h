// Strict reading of a YAML mapping onto configuration values (internal to config/).
//
// A MapReader walks one mapping: each read*() call names a key the schema knows and,
// if the key is in the file, overrides the value (so a file overrides the defaults
// key by key). finish() reports the keys that no read*() asked for as unknown, with a
// suggestion. Every problem is collected with its line; nothing throws.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "config/config.h"
#include "config/status.h"

namespace blurmatch::config_detail {

// The problems found while reading one document, and the lines of its keys.
class ParseLog {
 public:
  explicit ParseLog(ConfigOrigin& origin) : origin_(origin) {}
  // Records "<name> line <line>: <message>" (line 1-based; 0 leaves the line out).
  void error(int line, const std::string& message);
  void recordLine(const std::string& keyPath, int line) { origin_.lines[keyPath] = line; }
  bool ok() const { return errors_.empty(); }
  // InvalidArgument with every error, one per line in the order of the file; ok if there were none.
  Status toStatus() const;

 private:
  ConfigOrigin& origin_;
  std::vector<std::pair<int, std::string>> errors_;  // (line, message)
};

template <typename E>
struct EnumName {
  E value;
  std::string_view name;
};

class MapReader {
 public:
  // `node` should be a mapping; a null node reads as an empty one, anything else is
  // an error at its line. `prefix` is the key path of the mapping ("" or "trigger.").
  MapReader(const YAML::Node& node, std::string prefix, ParseLog& log);

  void readInt(std::string_view key, int& out);
  void readDouble(std::string_view key, double& out);
  // A scalar as text; with allowNull a null value (~ or nothing) reads as "".
  void readString(std::string_view key, std::string& out, bool allowNull = false);
  // An integer, or null (~) for none.
  void readOptionalInt(std::string_view key, std::optional<int>& out);
  // A sequence of scalars ([] or null for none); replaces the whole list.
  void readStringList(std::string_view key, std::vector<std::string>& out);
  // on | off
  void readOnOff(std::string_view key, bool& out);

  template <typename E>
  void readEnum(std::string_view key, E& out, std::span<const EnumName<E>> names) {
    std::vector<std::string> allowed;
    for (const auto& n : names) allowed.emplace_back(n.name);
    std::string text;
    if (!readEnumText(key, allowed, text)) return;
    for (const auto& n : names)
      if (n.name == text) out = n.value;
  }

  // The reader of the nested mapping at `key` (an empty one if the key is absent).
  MapReader section(std::string_view key);
  // A reader for each mapping of the sequence at `key` (none if the key is
  // absent or null), with key paths "key[i].".
  std::vector<MapReader> sectionList(std::string_view key);

  // Reports the keys of this mapping that were never asked for.
  void finish();

 private:
  struct Entry {
    std::string key;
    int line = 0;  // 1-based line of the key
    YAML::Node value;
    bool used = false;
  };
  // The value at `key` if present (marks it used, records its line), else nullptr.
  const Entry* find(std::string_view key);
  std::string path(std::string_view key) const { return prefix_ + std::string(key); }
  bool readEnumText(std::string_view key, const std::vector<std::string>& allowed, std::string& out);
  void typeError(const Entry& e, std::string_view expected);

  std::string prefix_;
  ParseLog& log_;
  std::vector<Entry> entries_;
  std::vector<std::string> known_;
};

// Parses YAML text; a syntax error is InvalidArgument "<name> line N: YAML syntax error: ...".
Expected<YAML::Node> parseYamlText(std::string_view text, std::string_view name);

}  // namespace blurmatch::config_detail

// The one way blurmatch parses JSON and YAML text: strict and bounded.
//
// Both parsers refuse, with the place named, what the libraries would accept
// silently or crash on:
//   - a key given twice in one object or mapping (the libraries keep the last);
//   - nesting deeper than limits::kMaxNesting (a recursive reader overflows the stack);
//   - JSON numbers outside a double's range (nlohmann throws out_of_range);
//   - YAML whose aliases expand beyond limits::kMaxYamlNodes (an alias bomb is
//     small on disk and gigabytes in memory), and a second YAML document.
// Neither throws: every library exception becomes an InvalidArgument that starts
// with `where` (the file's path, and the line where it is known).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace YAML {
class Node;
}

namespace blurmatch {

// The memory a parsed JSON document may take at its peak, counted as it is built
// (nlohmann's DOM costs 16 bytes for a number and 80 for an empty object: tens of
// times the text's `{},`; a growing array's vector its old buffer and its new one):
// limits::kJsonMemoryPerByte bytes for each byte of text, and
// limits::kJsonMemoryFloorBytes more. One budget may be shared by several texts
// (the lines of one JSON Lines file, whose records keep what they parsed).
class JsonBudget {
 public:
  static JsonBudget forText(size_t textBytes);
  explicit JsonBudget(int64_t bytes) : left_(bytes), total_(bytes) {}
  // Takes `bytes`, or returns false (taking nothing) when fewer are left.
  bool take(int64_t bytes);
  // Gives back what was taken and is freed (a vector's old buffer).
  void give(int64_t bytes);
  int64_t left() const { return left_; }
  // "its JSON values would take more than N MiB of memory (...)".
  std::string refusal() const;

 private:
  int64_t left_;
  int64_t total_;
};

// The memory a value takes, as JsonBudget counts it (for what a reader keeps of a
// parsed document).
int64_t jsonMemoryBytes(const nlohmann::json& value);

// Parses one JSON value, in time and memory linear in the text (a UTF-8 byte
// order mark at its start is skipped). Errors read "<where>: <what>", naming the
// key path where there is one. Without a budget the text gets its own,
// JsonBudget::forText(text.size()).
Expected<nlohmann::json> parseJsonStrict(std::string_view text, const std::string& where);
Expected<nlohmann::json> parseJsonStrict(std::string_view text, const std::string& where, JsonBudget* budget);

// The text with every line end made LF: CR LF and a lone CR (old Mac files) each
// become LF, and a UTF-8 byte order mark at its start is dropped. YAML's own
// rule for line breaks; the OBJ and calibration readers use it too.
std::string withLfLineEnds(std::string_view text);

// Checks YAML text before it is loaded: one document at most, no key twice in a
// mapping, nesting and alias expansion within the limits. Line breaks are LF,
// CR LF or CR (YAML 1.2), a UTF-8 byte order mark is allowed; UTF-16 and UTF-32
// are refused. InvalidArgument "<where> line N: ..." otherwise.
Status checkYamlText(std::string_view text, const std::string& where);

// checkYamlText, then YAML::Load; a yaml-cpp exception becomes InvalidArgument
// "<where> line N: YAML syntax error: ...". An empty text loads as a null node.
// (Include <yaml-cpp/yaml.h> to call it.)
Expected<YAML::Node> loadYamlStrict(std::string_view text, const std::string& where);

}  // namespace blurmatch

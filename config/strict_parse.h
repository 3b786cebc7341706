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

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace YAML {
class Node;
}

namespace blurmatch {

// Parses one JSON value. Errors read "<where>: <what> (at <key path>)".
Expected<nlohmann::json> parseJsonStrict(std::string_view text, const std::string& where);

// Checks YAML text before it is loaded: one document at most, no key twice in a
// mapping, nesting and alias expansion within the limits. InvalidArgument
// "<where> line N: ..." otherwise.
Status checkYamlText(std::string_view text, const std::string& where);

// checkYamlText, then YAML::Load; a yaml-cpp exception becomes InvalidArgument
// "<where> line N: YAML syntax error: ...". An empty text loads as a null node.
// (Include <yaml-cpp/yaml.h> to call it.)
Expected<YAML::Node> loadYamlStrict(std::string_view text, const std::string& where);

}  // namespace blurmatch

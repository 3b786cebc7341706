// Small text helpers shared by the configuration code (internal to config/).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace blurmatch::config_detail {

// The shortest decimal text that reads back to exactly `value` ("30", "0.1", "2.5e-05").
std::string formatNumber(double value);

// `value` rounded to the nearest integer, as text ("33333"): for messages in us.
std::string formatRounded(double value);

// The candidate closest to `word` by edit distance (a swap of neighbours counts 1,
// case ignored), if it is close enough to be a likely typo; nothing otherwise.
std::optional<std::string> closestMatch(std::string_view word, const std::vector<std::string>& candidates);

// "a, b, c"
std::string joinNames(const std::vector<std::string>& names);

// A YAML double-quoted scalar: "text" with \\ \" and control characters escaped.
std::string quoteYaml(std::string_view text);

}  // namespace blurmatch::config_detail

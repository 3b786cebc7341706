// A YAML or JSON document as nlohmann::json with the source line of every key
// path, and typed getters whose errors name the path and the line:
//   "scene.yaml line 12: frames[2].r_px: must be >= 0 (got -1)".
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace blurmatch::hwsim {

// A closed (or open, per bound) interval a number must lie in.
struct NumberRange {
  double lo = -1e300, hi = 1e300;
  bool loOpen = false, hiOpen = false;
};

class KeyTree {
 public:
  // Parses YAML text (a JSON document is YAML too). InvalidArgument naming the
  // source and line on a syntax error.
  static Expected<KeyTree> fromYaml(std::string_view text, std::string source);
  // Wraps a JSON value (no line numbers); `source` e.g. "truth.jsonl line 3".
  static KeyTree fromJson(nlohmann::json root, std::string source);

  const nlohmann::json& root() const { return root_; }
  const std::string& source() const { return source_; }

  // InvalidArgument "<source>[ line N]: <path>: <message>".
  Status error(const std::string& path, const std::string& message) const;

  // Checks that `obj` (at `path`) is an object holding only `known` keys.
  Status checkObject(const nlohmann::json& obj, const std::string& path, const std::vector<std::string>& known) const;

  // A number at obj[key]: `fallback` if absent (error if absent and no fallback),
  // checked against [lo, hi] (inclusive unless the bound is open).
  using Range = NumberRange;
  Expected<double> number(const nlohmann::json& obj, const std::string& path, const std::string& key,
                          std::optional<double> fallback, Range range = {}) const;
  Expected<std::optional<double>> optionalNumber(const nlohmann::json& obj, const std::string& path,
                                                 const std::string& key, Range range = {}) const;
  Expected<int64_t> integer(const nlohmann::json& obj, const std::string& path, const std::string& key,
                            std::optional<int64_t> fallback, int64_t lo, int64_t hi) const;
  Expected<bool> boolean(const nlohmann::json& obj, const std::string& path, const std::string& key,
                         bool fallback) const;
  Expected<std::string> string(const nlohmann::json& obj, const std::string& path, const std::string& key,
                               std::optional<std::string> fallback) const;
  // A list of exactly n finite numbers.
  Expected<std::vector<double>> vector(const nlohmann::json& obj, const std::string& path, const std::string& key,
                                       size_t n, std::optional<std::vector<double>> fallback) const;

  static std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

 private:
  nlohmann::json root_;
  std::string source_;
  std::map<std::string, int> lines_;  // 1-based
};

}  // namespace blurmatch::hwsim

// Internal to the session library: reading typed fields from a JSON object with
// errors that name the file, line and key, and the spec-ordered JSON writers.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "config/status.h"
#include "session/session.h"

namespace blurmatch::session {

// A value as a short piece of JSON for an error message ("\"abc\"", "12.5", "{...}").
std::string briefJson(const nlohmann::json& value);

// One line of JSON text (no newline) that never throws: invalid UTF-8 is replaced.
std::string dumpLine(const nlohmann::ordered_json& value);

// The records in the spec's key order (toJson() returns the same content).
nlohmann::ordered_json toOrderedJson(const SessionInfo& info);
nlohmann::ordered_json toOrderedJson(const FrameRecord& frame);
nlohmann::ordered_json toOrderedJson(const TruthRecord& truth);

// Reads fields of one JSON object. Errors read
//   "<where>: <prefix><key>: expected <what>, got <value>"  or  "<where>: <prefix><key>: missing (...)".
// A key whose value is null counts as absent. rest() returns the keys not read.
class FieldReader {
 public:
  FieldReader(const nlohmann::json& object, std::string where, std::string prefix)
      : obj_(object), where_(std::move(where)), prefix_(std::move(prefix)) {}

  bool has(const std::string& key) const;
  const nlohmann::json& raw(const std::string& key) const { return obj_.at(key); }
  void markUsed(const std::string& key) { used_.insert(key); }

  Status error(const std::string& key, const std::string& expected, const nlohmann::json* value) const;

  Expected<std::optional<int64_t>> optionalInt(const std::string& key, int64_t min, int64_t max,
                                               const std::string& expected);
  Expected<int64_t> requiredInt(const std::string& key, int64_t min, int64_t max, const std::string& expected);
  Expected<std::optional<double>> optionalNumber(const std::string& key, double min, double max,
                                                 const std::string& expected, bool exclusiveMin = false);
  Expected<double> requiredNumber(const std::string& key, double min, double max, const std::string& expected,
                                  bool exclusiveMin = false);
  Expected<std::optional<std::string>> optionalString(const std::string& key, bool allowEmpty);
  Expected<std::string> requiredString(const std::string& key);
  // nullptr when absent; InvalidArgument when present and not an object.
  Expected<const nlohmann::json*> optionalObject(const std::string& key);
  Expected<const nlohmann::json*> requiredObject(const std::string& key);
  Expected<std::array<double, 3>> requiredVec3(const std::string& key);

  nlohmann::json rest() const;

 private:
  Status missing(const std::string& key, const std::string& expected) const;
  const nlohmann::json& obj_;
  std::string where_;
  std::string prefix_;
  std::set<std::string> used_;
};

}  // namespace blurmatch::session

#include "session/session_json_util.h"

#include <cmath>
#include <limits>

namespace blurmatch::session {

using nlohmann::json;

std::string briefJson(const json& value) {
  std::string text = value.dump(-1, ' ', false, json::error_handler_t::replace);
  constexpr size_t kMax = 48;
  if (text.size() > kMax) text = text.substr(0, kMax) + "...";
  return text;
}

std::string dumpLine(const nlohmann::ordered_json& value) {
  return value.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

bool FieldReader::has(const std::string& key) const {
  auto it = obj_.find(key);
  return it != obj_.end() && !it->is_null();
}

Status FieldReader::error(const std::string& key, const std::string& expected, const json* value) const {
  std::string msg = where_ + ": " + prefix_ + key + ": " + expected;
  if (value) msg += ", got " + briefJson(*value);
  return invalidArgument(msg);
}

Status FieldReader::missing(const std::string& key, const std::string& expected) const {
  return invalidArgument(where_ + ": " + prefix_ + key + ": missing (expected " + expected + ")");
}

Expected<std::optional<int64_t>> FieldReader::optionalInt(const std::string& key, int64_t min, int64_t max,
                                                          const std::string& expected) {
  used_.insert(key);
  if (!has(key)) return std::optional<int64_t>();
  const json& v = obj_.at(key);
  if (!v.is_number_integer()) return error(key, "expected " + expected, &v);
  if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
    return error(key, "expected " + expected, &v);
  int64_t x = v.get<int64_t>();
  if (x < min || x > max) return error(key, "expected " + expected, &v);
  return std::optional<int64_t>(x);
}

Expected<int64_t> FieldReader::requiredInt(const std::string& key, int64_t min, int64_t max,
                                           const std::string& expected) {
  BM_ASSIGN_OR_RETURN(auto v, optionalInt(key, min, max, expected));
  if (!v) return missing(key, expected);
  return *v;
}

Expected<std::optional<double>> FieldReader::optionalNumber(const std::string& key, double min, double max,
                                                            const std::string& expected, bool exclusiveMin) {
  used_.insert(key);
  if (!has(key)) return std::optional<double>();
  const json& v = obj_.at(key);
  if (!v.is_number()) return error(key, "expected " + expected, &v);
  double x = v.get<double>();
  if (!std::isfinite(x) || x < min || x > max || (exclusiveMin && x == min)) return error(key, "expected " + expected, &v);
  return std::optional<double>(x);
}

Expected<double> FieldReader::requiredNumber(const std::string& key, double min, double max,
                                             const std::string& expected, bool exclusiveMin) {
  BM_ASSIGN_OR_RETURN(auto v, optionalNumber(key, min, max, expected, exclusiveMin));
  if (!v) return missing(key, expected);
  return *v;
}

Expected<std::optional<std::string>> FieldReader::optionalString(const std::string& key, bool allowEmpty) {
  used_.insert(key);
  if (!has(key)) return std::optional<std::string>();
  const json& v = obj_.at(key);
  const char* expected = allowEmpty ? "expected a string" : "expected a non-empty string";
  if (!v.is_string()) return error(key, expected, &v);
  std::string s = v.get<std::string>();
  if (s.empty() && !allowEmpty) return error(key, expected, &v);
  return std::optional<std::string>(std::move(s));
}

Expected<std::string> FieldReader::requiredString(const std::string& key) {
  BM_ASSIGN_OR_RETURN(auto v, optionalString(key, /*allowEmpty=*/true));
  if (!v) return missing(key, "a string");
  return *v;
}

Expected<const json*> FieldReader::optionalObject(const std::string& key) {
  used_.insert(key);
  if (!has(key)) return static_cast<const json*>(nullptr);
  const json& v = obj_.at(key);
  if (!v.is_object()) return error(key, "expected a JSON object", &v);
  return &v;
}

Expected<const json*> FieldReader::requiredObject(const std::string& key) {
  BM_ASSIGN_OR_RETURN(const json* v, optionalObject(key));
  if (!v) return missing(key, "a JSON object");
  return v;
}

Expected<std::array<double, 3>> FieldReader::requiredVec3(const std::string& key) {
  used_.insert(key);
  const char* expected = "expected an array of 3 numbers";
  if (!has(key)) return missing(key, "an array of 3 numbers");
  const json& v = obj_.at(key);
  if (!v.is_array() || v.size() != 3) return error(key, expected, &v);
  std::array<double, 3> out{};
  for (size_t i = 0; i < 3; ++i) {
    if (!v[i].is_number()) return error(key, expected, &v);
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) return error(key, expected, &v);
  }
  return out;
}

json FieldReader::rest() const {
  json out = json::object();
  for (auto it = obj_.begin(); it != obj_.end(); ++it) {
    if (!used_.count(it.key())) out[it.key()] = it.value();
  }
  return out;
}

}  // namespace blurmatch::session

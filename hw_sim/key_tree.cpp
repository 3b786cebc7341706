#include "hw_sim/key_tree.h"

#include "config/strict_parse.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace blurmatch::hwsim {
namespace {

using nlohmann::json;

json scalarToJson(const YAML::Node& node) {
  const std::string& s = node.Scalar();
  if (node.Tag() == "!") return s;  // quoted: a string
  if (s.empty() || s == "~" || s == "null" || s == "Null" || s == "NULL") return nullptr;
  if (s == "true" || s == "True" || s == "TRUE") return true;
  if (s == "false" || s == "False" || s == "FALSE") return false;
  int64_t i = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), i);
  if (ec == std::errc() && p == s.data() + s.size()) return i;
  char* end = nullptr;
  const double d = std::strtod(s.c_str(), &end);
  if (end == s.c_str() + s.size() && std::isfinite(d)) return d;
  if (s == ".inf" || s == ".nan" || s == "-.inf") return s;  // not numbers we accept
  return s;
}

void convert(const YAML::Node& node, const std::string& path, json& out, std::map<std::string, int>& lines) {
  lines[path] = node.Mark().line + 1;
  switch (node.Type()) {
    case YAML::NodeType::Map:
      out = json::object();
      for (const auto& kv : node) {
        const std::string key = kv.first.Scalar();
        const std::string sub = KeyTree::join(path, key);
        lines[sub] = kv.first.Mark().line + 1;
        json v;
        convert(kv.second, sub, v, lines);
        lines[sub] = kv.first.Mark().line + 1;
        out[key] = std::move(v);
      }
      break;
    case YAML::NodeType::Sequence: {
      out = json::array();
      size_t i = 0;
      for (const auto& item : node) {
        json v;
        convert(item, path + "[" + std::to_string(i++) + "]", v, lines);
        out.push_back(std::move(v));
      }
      break;
    }
    case YAML::NodeType::Scalar:
      out = scalarToJson(node);
      break;
    default:
      out = nullptr;
  }
}

// A value for a message: never throws (invalid UTF-8 is replaced), and short.
std::string shown(const json& v) {
  std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

Expected<KeyTree> KeyTree::fromYaml(std::string_view text, std::string source) {
  KeyTree t;
  t.source_ = std::move(source);
  BM_ASSIGN_OR_RETURN(YAML::Node node, loadYamlStrict(text, t.source_));
  if (!node.IsDefined() || node.IsNull())
    return invalidArgument(t.source_ + ": the file is empty (or holds only comments); expected a mapping of keys to values");
  try {
    convert(node, "", t.root_, t.lines_);
  } catch (const YAML::Exception& e) {
    return invalidArgument(t.source_ + " line " + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  return t;
}

KeyTree KeyTree::fromJson(nlohmann::json root, std::string source) {
  KeyTree t;
  t.root_ = std::move(root);
  t.source_ = std::move(source);
  return t;
}

Status KeyTree::error(const std::string& path, const std::string& message) const {
  std::string where = source_;
  std::string p = path;
  while (true) {
    auto it = lines_.find(p);
    if (it != lines_.end()) {
      if (it->second > 0) where += " line " + std::to_string(it->second);
      break;
    }
    const auto cut = p.find_last_of(".[");
    if (cut == std::string::npos || p.empty()) break;
    p = p.substr(0, cut);
  }
  return invalidArgument(where + ": " + (path.empty() ? std::string("(top level)") : path) + ": " + message);
}

Status KeyTree::checkObject(const json& obj, const std::string& path, const std::vector<std::string>& known) const {
  if (!obj.is_object()) return error(path, "must be a mapping of keys to values");
  for (const auto& [key, value] : obj.items()) {
    bool ok = false;
    for (const auto& k : known) ok = ok || k == key;
    if (!ok) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      return error(join(path, key), "unknown key (known here: " + list + ")");
    }
  }
  return Status::ok();
}

Expected<std::optional<double>> KeyTree::optionalNumber(const json& obj, const std::string& path,
                                                        const std::string& key, Range r) const {
  const std::string p = join(path, key);
  if (!obj.contains(key) || obj[key].is_null()) return std::optional<double>{};
  const json& v = obj[key];
  if (!v.is_number()) return error(p, "must be a number (got " + shown(v) + ")");
  const double d = v.get<double>();
  if (!std::isfinite(d)) return error(p, "must be finite");
  if (r.loOpen ? !(d > r.lo) : !(d >= r.lo)) return error(p, std::string("must be ") + (r.loOpen ? "> " : ">= ") + fmt(r.lo) + " (got " + fmt(d) + ")");
  if (r.hiOpen ? !(d < r.hi) : !(d <= r.hi)) return error(p, std::string("must be ") + (r.hiOpen ? "< " : "<= ") + fmt(r.hi) + " (got " + fmt(d) + ")");
  return std::optional<double>{d};
}

Expected<double> KeyTree::number(const json& obj, const std::string& path, const std::string& key,
                                 std::optional<double> fallback, Range r) const {
  BM_ASSIGN_OR_RETURN(auto v, optionalNumber(obj, path, key, r));
  if (v) return *v;
  if (fallback) return *fallback;
  return error(join(path, key), "missing (a number is required)");
}

Expected<int64_t> KeyTree::integer(const json& obj, const std::string& path, const std::string& key,
                                   std::optional<int64_t> fallback, int64_t lo, int64_t hi) const {
  const std::string p = join(path, key);
  if (!obj.contains(key) || obj[key].is_null()) {
    if (fallback) return *fallback;
    return error(p, "missing (an integer is required)");
  }
  const json& v = obj[key];
  if (!v.is_number_integer()) return error(p, "must be an integer (got " + shown(v) + ")");
  const int64_t i = v.get<int64_t>();
  if (i < lo || i > hi)
    return error(p, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " + std::to_string(i) + ")");
  return i;
}

Expected<bool> KeyTree::boolean(const json& obj, const std::string& path, const std::string& key, bool fallback) const {
  if (!obj.contains(key) || obj[key].is_null()) return fallback;
  if (!obj[key].is_boolean()) return error(join(path, key), "must be true or false (got " + shown(obj[key]) + ")");
  return obj[key].get<bool>();
}

Expected<std::string> KeyTree::string(const json& obj, const std::string& path, const std::string& key,
                                      std::optional<std::string> fallback) const {
  if (!obj.contains(key) || obj[key].is_null()) {
    if (fallback) return *fallback;
    return error(join(path, key), "missing (a string is required)");
  }
  if (!obj[key].is_string()) return error(join(path, key), "must be a string (got " + shown(obj[key]) + ")");
  return obj[key].get<std::string>();
}

Expected<std::vector<double>> KeyTree::vector(const json& obj, const std::string& path, const std::string& key,
                                              size_t n, std::optional<std::vector<double>> fallback) const {
  const std::string p = join(path, key);
  if (!obj.contains(key) || obj[key].is_null()) {
    if (fallback) return *fallback;
    return error(p, "missing (a list of " + std::to_string(n) + " numbers is required)");
  }
  const json& v = obj[key];
  if (!v.is_array() || v.size() != n) return error(p, "must be a list of " + std::to_string(n) + " numbers (got " + shown(v) + ")");
  std::vector<double> out;
  for (size_t i = 0; i < n; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
      return error(p + "[" + std::to_string(i) + "]", "must be a finite number (got " + shown(v[i]) + ")");
    out.push_back(v[i].get<double>());
  }
  return out;
}

}  // namespace blurmatch::hwsim

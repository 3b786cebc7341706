#include "session/camera_model_file.h"

#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "config/effect_gain.h"
#include "config/effect_vocabulary.h"
#include "config/files.h"
#include "config/lens_distortion.h"
#include "config/limits.h"
#include "config/strict_parse.h"
#include "config/validators.h"

namespace blurmatch::session {
namespace {

// Round-trip precision (17 significant digits), null for a non-finite value.
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

std::string list(const std::vector<double>& v) {
  std::string out = "[";
  for (size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + num(v[i]);
  return out + "]";
}

// A YAML string that stays one plain scalar (quoted, JSON escapes).
std::string quoted(const std::string& s) { return nlohmann::json(s).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

// A flow mapping of an nlohmann object of numbers or lists of numbers.
std::string flow(const nlohmann::ordered_json& j) {
  std::string out = "{";
  bool first = true;
  for (const auto& [k, v] : j.items()) {
    out += (first ? "" : ", ") + k + ": ";
    first = false;
    if (v.is_array()) {
      std::vector<double> xs;
      for (const auto& x : v) xs.push_back(x.is_number() ? x.get<double>() : std::nan(""));
      out += list(xs);
    } else {
      out += v.is_number() ? num(v.get<double>()) : "null";
    }
  }
  return out + "}";
}

// YAML -> nlohmann (scalars that parse as numbers become numbers), with the
// line of every node for errors.
struct Reader {
  std::string source;
  std::string where(const YAML::Node& n, const std::string& key) const {
    const int line = n.Mark().line;
    return source + (line >= 0 ? " line " + std::to_string(line + 1) : "") + ": " + key;
  }
};

Expected<nlohmann::json> toJson(const YAML::Node& n, const Reader& r, const std::string& key, int depth) {
  if (depth > 16) return invalidArgument(r.where(n, key) + ": nested too deeply");
  switch (n.Type()) {
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined:
      return nlohmann::json();
    case YAML::NodeType::Scalar: {
      const std::string s = n.Scalar();
      if (n.Tag() != "!" && !s.empty()) {
        std::istringstream in(s);
        double v = 0;
        in >> v;
        if (in && in.eof()) {
          if (!std::isfinite(v)) return invalidArgument(r.where(n, key) + ": " + s + " is not a finite number");
          return nlohmann::json(v);
        }
        if (s == "null" || s == "~") return nlohmann::json();
      }
      return nlohmann::json(s);
    }
    case YAML::NodeType::Sequence: {
      nlohmann::json a = nlohmann::json::array();
      for (size_t i = 0; i < n.size(); ++i) {
        BM_ASSIGN_OR_RETURN(auto v, toJson(n[i], r, key + "[" + std::to_string(i) + "]", depth + 1));
        a.push_back(std::move(v));
      }
      return a;
    }
    case YAML::NodeType::Map: {
      nlohmann::json o = nlohmann::json::object();
      for (const auto& kv : n) {
        const std::string k = kv.first.as<std::string>();
        const std::string sub = key.empty() ? k : key + "." + k;
        if (o.contains(k)) return invalidArgument(r.where(kv.first, sub) + ": given twice");
        BM_ASSIGN_OR_RETURN(auto v, toJson(kv.second, r, sub, depth + 1));
        o[k] = std::move(v);
      }
      return o;
    }
  }
  return nlohmann::json();
}

Status checkKeys(const nlohmann::json& o, const std::string& where, const std::set<std::string>& known) {
  if (!o.is_object()) return invalidArgument(where + ": expected a mapping");
  for (const auto& [k, v] : o.items())
    if (!known.count(k)) {
      std::string names;
      for (const auto& n : known) names += (names.empty() ? "" : ", ") + n;
      const bool top = where.size() >= 2 && where.compare(where.size() - 2, 2, ": ") == 0;
      return invalidArgument(where + (top ? "" : ".") + k + ": unknown key (known: " + names + ")");
    }
  return Status::ok();
}

Expected<double> number(const nlohmann::json& o, const std::string& where, const std::string& key,
                        std::optional<double> fallback, double lo, double hi) {
  if (!o.contains(key) || o.at(key).is_null()) {
    if (fallback) return *fallback;
    return invalidArgument(where + "." + key + ": missing");
  }
  const auto& v = o.at(key);
  if (!v.is_number()) return invalidArgument(where + "." + key + ": must be a number");
  const double x = v.get<double>();
  if (!(x >= lo && x <= hi))
    return invalidArgument(where + "." + key + ": " + num(x) + " is outside [" + num(lo) + ", " + num(hi) + "]");
  return x;
}

Expected<std::array<double, 5>> five(const nlohmann::json& o, const std::string& where, const std::string& key) {
  std::array<double, 5> out{};
  if (!o.contains(key)) return out;
  const auto& v = o.at(key);
  if (!v.is_array() || v.size() != 5)
    return invalidArgument(where + "." + key + ": expected OpenCV's 5 coefficients [k1, k2, p1, p2, k3]");
  for (size_t i = 0; i < 5; ++i) {
    if (v[i].is_null()) {
      out[i] = std::nan("");
      continue;
    }
    if (!v[i].is_number()) return invalidArgument(where + "." + key + "[" + std::to_string(i) + "]: must be a number");
    out[i] = v[i].get<double>();
    if (std::abs(out[i]) > 100)
      return invalidArgument(where + "." + key + "[" + std::to_string(i) + "]: " + num(out[i]) + " is outside [-100, 100]");
  }
  return out;
}

// Each parameter's "<key>_sigma" (NaN where absent), in the vocabulary's order.
std::vector<double> sigmasFromJson(const vocab::EffectSpec& spec, const nlohmann::json& params) {
  std::vector<double> out(spec.params.size(), std::nan(""));
  for (size_t k = 0; k < spec.params.size(); ++k) {
    const auto& p = spec.params[k];
    const std::string key = p.json + "_sigma";
    if (!params.is_object() || !params.contains(key)) continue;
    const auto& s = params.at(key);
    const auto& x = p.jsonIndex >= 0 ? (s.is_array() && s.size() > size_t(p.jsonIndex) ? s[p.jsonIndex] : nullptr) : s;
    if (x.is_number()) out[k] = x.get<double>();
  }
  return out;
}

// The shared validators (config/validators.h) on what a model holds: `at` names the
// file and block ("camera.yaml: camera." or "camera.yaml: effects.vignetting.").
Status refuse(const validators::Check& bad, const std::string& at) {
  return bad ? invalidArgument(bad->toString(at)) : Status::ok();
}

// A session effect's values against the frame: a gain field radial about a
// centre of the effect's own (the parameters that default to the principal
// point) must stay positive over it, as the effect computes it (its gain hook,
// config/effect_gain.h).
Status checkEffectValues(const vocab::EffectSpec& spec, const std::vector<double>& values, const CameraModelFile& m,
                         const std::string& at) {
  const vocab::EffectGain gain = vocab::effectGain(spec.name);
  int cx = -1, cy = -1;
  for (size_t k = 0; k < spec.params.size(); ++k) {
    if (spec.params[k].byDefault == vocab::Default::kPrincipalPointX) cx = int(k);
    if (spec.params[k].byDefault == vocab::Default::kPrincipalPointY) cy = int(k);
  }
  if (!gain || cx < 0 || cy < 0 || values.size() != spec.params.size()) return Status::ok();
  std::vector<std::pair<std::string, double>> named;
  for (size_t k = 0; k < values.size(); ++k) named.emplace_back(spec.params[k].name, values[k]);
  const vocab::GainFrame frame{m.width, m.height, m.cx, m.cy};
  return refuse(validators::gainField([&](double x, double y) { return gain(values, frame, x, y); },
                                      values[size_t(cx)], values[size_t(cy)], named, m.width, m.height),
                at + ".");
}

// camera.pixel_format, source, device_id, serial: the record of the camera the
// model came from. A file without pixel_format predates the record (null).
Expected<std::optional<CameraModelFile::CameraRecord>> cameraRecordFromJson(const nlohmann::json& c,
                                                                             const std::string& where) {
  if (!c.contains("pixel_format")) return std::optional<CameraModelFile::CameraRecord>();
  CameraModelFile::CameraRecord rec;
  for (const auto& [key, field] : {std::pair<const char*, std::string*>{"pixel_format", &rec.pixelFormat},
                                   {"source", &rec.source}, {"device_id", &rec.deviceId}, {"serial", &rec.serial}}) {
    if (!c.contains(key) || c.at(key).is_null()) continue;
    // A serial of digits reads as a number: taken back as the text it was.
    const auto& v = c.at(key);
    if (v.is_string()) {
      *field = v.get<std::string>();
    } else if (v.is_number()) {
      *field = num(v.get<double>());
    } else {
      return invalidArgument(where + "." + key + ": must be a string");
    }
    if (field->size() > 256) return invalidArgument(where + "." + key + ": longer than 256 characters");
  }
  if (rec.pixelFormat.empty()) return invalidArgument(where + ".pixel_format: must not be empty");
  return std::optional<CameraModelFile::CameraRecord>(rec);
}

}  // namespace

CameraModelFile::CameraRecord cameraRecordOf(const SessionInfo& info) {
  CameraModelFile::CameraRecord rec;
  rec.pixelFormat = info.camera.pixelFormat;
  rec.source = info.source;
  if (info.extra.is_object() && info.extra.contains("acquisition") && info.extra.at("acquisition").is_object()) {
    const auto& a = info.extra.at("acquisition");
    if (a.contains("device_id") && a.at("device_id").is_string()) rec.deviceId = a.at("device_id").get<std::string>();
    if (a.contains("serial") && a.at("serial").is_string()) rec.serial = a.at("serial").get<std::string>();
  }
  return rec;
}

const std::vector<double>* CameraModelFile::values(const std::string& effect) const {
  for (const auto& e : effects)
    if (e.name == effect) return &e.values;
  return nullptr;
}

std::optional<double> CameraModelFile::value(const std::string& effect, const std::string& param) const {
  const auto* v = values(effect);
  const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find(effect);
  if (!v || !spec) return std::nullopt;
  const int k = spec->paramIndex(param);
  if (k < 0 || static_cast<size_t>(k) >= v->size()) return std::nullopt;
  return (*v)[static_cast<size_t>(k)];
}

bool CameraModelFile::hasDistortion() const { return lens::any(distortion); }

Status writeCameraModel(const std::string& path, const CameraModelFile& m) {
  std::ostringstream o;
  o << "# What `blurmatch diagnose` learned about the camera (docs/camera-model.md).\n";
  o << "format: " << kCameraModelFormat << "\n";
  o << "created_by: " << quoted(m.createdBy) << "\n";
  o << "session: " << quoted(m.session) << "\n";
  o << "camera:\n";
  o << "  width: " << m.width << "\n  height: " << m.height << "\n  bit_depth: " << m.bitDepth << "\n";
  if (m.record) {  // the camera it came from
    o << "  pixel_format: " << quoted(m.record->pixelFormat) << "\n";
    if (!m.record->source.empty()) o << "  source: " << quoted(m.record->source) << "\n";
    if (!m.record->deviceId.empty()) o << "  device_id: " << quoted(m.record->deviceId) << "\n";
    if (!m.record->serial.empty()) o << "  serial: " << quoted(m.record->serial) << "\n";
  }
  o << "  fx: " << num(m.fx) << "\n  fy: " << num(m.fy) << "\n  cx: " << num(m.cx) << "\n  cy: " << num(m.cy) << "\n";
  o << "  distortion: " << list({m.distortion.begin(), m.distortion.end()}) << "  # k1, k2, p1, p2, k3\n";
  o << "  distortion_sigma: " << list({m.distortionSigma.begin(), m.distortionSigma.end()}) << "\n";
  o << "model: [";
  for (size_t i = 0; i < m.model.size(); ++i) o << (i ? ", " : "") << m.model[i];
  o << "]\n";
  o << "effects:" << (m.effects.empty() ? " {}" : "") << "\n";
  for (const auto& e : m.effects) {
    const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find(e.name);
    if (!spec) return invalidArgument(path + ": effect \"" + e.name + "\" is not in the vocabulary");
    nlohmann::ordered_json j = vocab::paramsToJson(*spec, e.values);
    j.update(vocab::paramsToJson(*spec, e.sigmas, "_sigma"));
    o << "  " << e.name << ": " << flow(j) << "\n";
  }
  o << "noise: {read_dn: " << num(m.readDn) << ", shot_dn2_per_dn: " << num(m.shotDn2PerDn) << "}  # output signal\n";
  if (m.noiseLinear)
    o << "noise_linear: {read_dn: " << num((*m.noiseLinear)[0]) << ", shot_dn2_per_dn: " << num((*m.noiseLinear)[1])
      << "}\n";
  o << "fit: {chi2_dof: " << num(m.chi2Dof) << ", frames: " << m.frames << ", pixels: " << m.pixels << "}\n";
  return writeFileAtomic(path, o.str());
}

Expected<CameraModelFile> parseCameraModel(const std::string& text, const std::string& source) {
  Reader r{source};
  BM_ASSIGN_OR_RETURN(YAML::Node root, loadYamlStrict(text, source));
  Expected<nlohmann::json> parsed = nlohmann::json();
  try {
    parsed = toJson(root, r, "", 0);
  } catch (const YAML::Exception& e) {
    return invalidArgument(source + " line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!parsed) return parsed.status();
  const nlohmann::json& j = *parsed;
  if (!j.is_object()) return invalidArgument(source + ": not a camera model file (expected a mapping)");
  if (!j.contains("format") || !j.at("format").is_string())
    return invalidArgument(source + ": format: missing (expected " + kCameraModelFormat + ")");
  const std::string format = j.at("format").get<std::string>();
  if (format != kCameraModelFormat)
    return unsupported(source + ": format \"" + format + "\": this build reads " + kCameraModelFormat);
  BM_RETURN_IF_ERROR(checkKeys(j, source + ": ", {"format", "created_by", "session", "camera", "model", "effects",
                                                 "noise", "noise_linear", "fit"}));
  CameraModelFile m;
  if (j.contains("created_by") && j["created_by"].is_string()) m.createdBy = j["created_by"];
  if (j.contains("session") && j["session"].is_string()) m.session = j["session"];
  const std::string cw = source + ": camera";
  if (!j.contains("camera")) return invalidArgument(cw + ": missing");
  const auto& c = j.at("camera");
  BM_RETURN_IF_ERROR(
      checkKeys(c, cw, {"width", "height", "bit_depth", "fx", "fy", "cx", "cy", "distortion", "distortion_sigma",
                        "pixel_format", "source", "device_id", "serial"}));
  BM_ASSIGN_OR_RETURN(m.record, cameraRecordFromJson(c, cw));
  constexpr double kAny = std::numeric_limits<double>::max();  // finite; the shared validators judge the value
  BM_ASSIGN_OR_RETURN(double w, number(c, cw, "width", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(double h, number(c, cw, "height", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(double bits, number(c, cw, "bit_depth", 8.0, -kAny, kAny));
  BM_RETURN_IF_ERROR(refuse(validators::imageSize(w, h), cw + "."));
  BM_RETURN_IF_ERROR(refuse(validators::bitDepth(bits), cw + "."));
  m.width = static_cast<int>(w), m.height = static_cast<int>(h), m.bitDepth = static_cast<int>(bits);
  BM_ASSIGN_OR_RETURN(m.fx, number(c, cw, "fx", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(m.fy, number(c, cw, "fy", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(m.cx, number(c, cw, "cx", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(m.cy, number(c, cw, "cy", std::nullopt, -kAny, kAny));
  BM_ASSIGN_OR_RETURN(m.distortion, five(c, cw, "distortion"));
  for (size_t i = 0; i < 5; ++i)
    if (!std::isfinite(m.distortion[i]))
      return invalidArgument(cw + ".distortion[" + std::to_string(i) + "]: must be a number");
  {
    validators::Intrinsics k;
    k.fx = m.fx, k.fy = m.fy, k.cx = m.cx, k.cy = m.cy, k.distortion = m.distortion;
    BM_RETURN_IF_ERROR(refuse(validators::intrinsics(k, m.width, m.height), cw + "."));
  }
  BM_ASSIGN_OR_RETURN(m.distortionSigma, five(c, cw, "distortion_sigma"));
  if (j.contains("model")) {
    if (!j["model"].is_array()) return invalidArgument(source + ": model: expected a list of effect names");
    for (const auto& n : j["model"]) {
      if (!n.is_string() || !vocab::Vocabulary::instance().find(n.get<std::string>()))
        return invalidArgument(source + ": model: " + n.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + " is not an effect of the vocabulary");
      m.model.push_back(n.get<std::string>());
    }
  }
  if (j.contains("effects") && !j["effects"].is_null()) {
    const auto& fx = j.at("effects");
    if (!fx.is_object()) return invalidArgument(source + ": effects: expected a mapping of effect names");
    for (const auto& [name, params] : fx.items()) {
      const std::string at = source + ": effects." + name;
      const vocab::EffectSpec* spec = vocab::Vocabulary::instance().find(name);
      if (!spec)
        return invalidArgument(at + ": not an effect (known: " + vocab::Vocabulary::instance().beyondBaseList() + ")");
      if (spec->base || spec->scope != vocab::Scope::kSession)
        return invalidArgument(at + ": a per-frame or base effect has no place in a camera model");
      BM_ASSIGN_OR_RETURN(auto values, vocab::paramsFromJson(*spec, params, at, true, vocab::PrincipalPoint{m.cx, m.cy}));
      BM_RETURN_IF_ERROR(checkEffectValues(*spec, values, m, at));
      m.effects.push_back({name, values, sigmasFromJson(*spec, params)});
    }
  }
  if (j.contains("noise")) {
    const auto& n = j.at("noise");
    BM_RETURN_IF_ERROR(checkKeys(n, source + ": noise", {"read_dn", "shot_dn2_per_dn"}));
    BM_ASSIGN_OR_RETURN(m.readDn, number(n, source + ": noise", "read_dn", 0.0, 0, 1e6));
    BM_ASSIGN_OR_RETURN(m.shotDn2PerDn, number(n, source + ": noise", "shot_dn2_per_dn", 0.0, -1e6, 1e6));
    BM_RETURN_IF_ERROR(refuse(validators::noiseModel(m.readDn, m.shotDn2PerDn, double((1 << m.bitDepth) - 1)),
                              source + ": noise."));
  }
  if (j.contains("noise_linear")) {
    const auto& n = j.at("noise_linear");
    BM_RETURN_IF_ERROR(checkKeys(n, source + ": noise_linear", {"read_dn", "shot_dn2_per_dn"}));
    BM_ASSIGN_OR_RETURN(double rd, number(n, source + ": noise_linear", "read_dn", 0.0, 0, 1e6));
    BM_ASSIGN_OR_RETURN(double sh, number(n, source + ": noise_linear", "shot_dn2_per_dn", 0.0, -1e6, 1e6));
    BM_RETURN_IF_ERROR(
        refuse(validators::noiseModel(rd, sh, double((1 << m.bitDepth) - 1)), source + ": noise_linear."));
    m.noiseLinear = std::array<double, 2>{rd, sh};
  }
  if (j.contains("fit")) {
    const auto& f = j.at("fit");
    BM_RETURN_IF_ERROR(checkKeys(f, source + ": fit", {"chi2_dof", "frames", "pixels"}));
    BM_ASSIGN_OR_RETURN(m.chi2Dof, number(f, source + ": fit", "chi2_dof", 0.0, 0, 1e300));
    BM_ASSIGN_OR_RETURN(double fr, number(f, source + ": fit", "frames", 0.0, 0, 1e9));
    BM_ASSIGN_OR_RETURN(double px, number(f, source + ": fit", "pixels", 0.0, 0, 1e15));
    m.frames = static_cast<int>(fr), m.pixels = static_cast<long long>(px);
  }
  return m;
}

Expected<CameraModelFile> readCameraModel(const std::string& path) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kYamlBytes));
  if (text.size() > (1u << 20)) return invalidArgument(path + ": larger than 1 MiB: not a camera model file");
  return parseCameraModel(text, path);
}

Expected<CameraModelFile> cameraModelFromDiagnosisJson(const std::string& text, const std::string& source,
                                                       const SessionInfo& info) {
  BM_ASSIGN_OR_RETURN(const nlohmann::json j, parseJsonStrict(text, source));
  if (!j.is_object() || !j.contains("model") || !j.contains("params") || !j.at("params").is_object() ||
      !j.at("model").is_array())
    return invalidArgument(source + ": not `blurmatch diagnose --json` output (no \"model\" and \"params\")");
  CameraModelFile m;
  m.createdBy = "blurmatch diagnose --json";
  m.width = info.camera.width, m.height = info.camera.height, m.bitDepth = info.camera.bitDepth;
  // A diagnosis carries no record of its camera: it is taken as the session's
  // (record left empty, so that the verbs say so).

  if (info.camera.intrinsics) {
    const Intrinsics& k = *info.camera.intrinsics;
    m.fx = k.fx, m.fy = k.fy, m.cx = k.cx, m.cy = k.cy, m.distortion = k.distortion;
  }
  const auto& vocabulary = vocab::Vocabulary::instance();
  for (const auto& n : j.at("model")) {
    if (!n.is_string() || !vocabulary.find(n.get<std::string>()))
      return invalidArgument(source + ": model: " + n.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
                             " is not an effect of the vocabulary");
    m.model.push_back(n.get<std::string>());
  }
  for (const auto& [name, params] : j.at("params").items()) {
    const vocab::EffectSpec* spec = vocabulary.find(name);
    const std::string at = source + ": params." + name;
    if (!spec) return invalidArgument(at + ": not an effect (known: " + vocabulary.beyondBaseList() + ")");
    if (spec->base || spec->scope != vocab::Scope::kSession || spec->plugin) continue;
    BM_ASSIGN_OR_RETURN(auto values, vocab::paramsFromJson(*spec, params, at, true, vocab::PrincipalPoint{m.cx, m.cy}));
    BM_RETURN_IF_ERROR(checkEffectValues(*spec, values, m, at));
    const std::vector<double> sigmas = sigmasFromJson(*spec, params);
    if (spec->stage == vocab::Stage::kGeometry && values.size() == 5) {
      // A fitted distortion adds to the calibration's, as in a saved model.
      for (size_t i = 0; i < 5; ++i) m.distortion[i] += values[i], m.distortionSigma[i] = sigmas[i];
      BM_RETURN_IF_ERROR(refuse(validators::distortion(m.distortion), at + ": the calibration's plus the fitted "));
      continue;
    }
    m.effects.push_back({name, values, sigmas});
  }
  if (j.contains("chi2_dof") && j.at("chi2_dof").is_number()) m.chi2Dof = j.at("chi2_dof").get<double>();
  return m;
}

Expected<CameraModelFile> readModelArgument(const std::string& path, const SessionInfo& info) {
  BM_ASSIGN_OR_RETURN(std::string text, readFile(path, limits::kReportJsonBytes));
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') return cameraModelFromDiagnosisJson(text, path, info);
  if (text.size() > (1u << 20)) return invalidArgument(path + ": larger than 1 MiB: not a camera model file");
  return parseCameraModel(text, path);
}

}  // namespace blurmatch::session

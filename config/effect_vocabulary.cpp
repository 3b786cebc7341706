#include "config/effect_vocabulary.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

namespace blurmatch::vocab {
namespace {

Param num(std::string name, std::string unit, double lower, double upper, double neutral, double step,
          std::string meaning) {
  Param p;
  p.name = std::move(name);
  p.unit = std::move(unit);
  p.lower = lower, p.upper = upper, p.neutral = neutral, p.step = step;
  p.json = p.name;
  p.meaning = std::move(meaning);
  return p;
}

Param listed(Param p, std::string key, int index) {
  p.json = std::move(key);
  p.jsonIndex = index;
  return p;
}

Param withDefault(Param p, Default d, double fallback = 0) {
  p.byDefault = d;
  p.fallback = fallback;
  return p;
}

Param withStart(Param p, double start) {
  p.start = start;
  return p;
}

std::vector<EffectSpec> builtIn() {
  std::vector<EffectSpec> v;
  auto add = [&](std::string name, std::string cause, std::string does, Scope scope, Stage stage, bool base,
                 std::vector<Param> params) -> EffectSpec& {
    EffectSpec e;
    e.name = std::move(name), e.cause = std::move(cause), e.does = std::move(does);
    e.scope = scope, e.stage = stage, e.base = base, e.params = std::move(params);
    v.push_back(std::move(e));
    return v.back();
  };
  // The base model (always on). `cause` and `does` are docs/effects.md's cells
  // (the contract's text, there word for word), held to them by a unit test.
  add("defocus", "the lens focused at another distance than the marker's",
      "uniform disk (pillbox) PSF of radius r, seed Eq. 2", Scope::kFrame, Stage::kOptics, true,
      {num("r_px", "px", 0.0, 30.0, 0.0, 1e-4, "the disk's radius r")});
  add("motion", "the marker (or the camera) moving during the exposure",
      "uniform linear motion during the exposure: a segment from -l to +l at angle theta, seed Eq. 3 "
      "(read u(x'-l) for the printed u(y'-l))",
      Scope::kFrame, Stage::kOptics, true,
      {num("l_px", "px", 0.0, 40.0, 0.0, 1e-4, "the segment's half-length l"),
       num("theta_rad", "rad", -10.0, 10.0, 0.0, 1e-5, "the segment's angle theta, image axes, from +x towards +y")});
  add("pixel_aperture", "each pixel collects the light over its whole light-sensitive area",
      "the sensor integrates light over the pixel's area (a 1 x 1 px box)", Scope::kSession, Stage::kSensor, true,
      {});
  add("photometry", "the print's reflectance under the scene's light, and the sensor's shot and read noise",
      "the ink's and the paper's levels in the frame, and the sensor noise (Poisson-Gaussian: shot noise + read "
      "noise)",
      Scope::kFrame, Stage::kSensor, true,
      {num("ink_dn", "DN", -1e5, 1e6, 0.0, 1e-3, "the ink's level in the frame (linear signal)"),
       num("paper_dn", "DN", -1e5, 1e6, 1.0, 1e-3, "the paper's level in the frame (linear signal)")});
  // Beyond the base model, in the order of image formation.
  add("lens_distortion", "radial and tangential distortion not in the session's intrinsics", "straight edges bend",
      Scope::kSession, Stage::kGeometry, false,
      {listed(num("k1", "", -2.0, 2.0, 0.0, 1e-6, "radial, r^2 (added to the intrinsics' k1)"), "coeffs", 0),
       listed(num("k2", "", -5.0, 5.0, 0.0, 1e-6, "radial, r^4"), "coeffs", 1),
       listed(num("p1", "", -0.1, 0.1, 0.0, 1e-7, "tangential"), "coeffs", 2),
       listed(num("p2", "", -0.1, 0.1, 0.0, 1e-7, "tangential"), "coeffs", 3),
       listed(num("k3", "", -10.0, 10.0, 0.0, 1e-6, "radial, r^6"), "coeffs", 4)});
  add("defocus_gradient", "depth varies over a tilted marker, and the defocus radius with it (thin lens, seed Eq. 1)",
      "r varies across the marker: r(w) = r_px * abs(1/w_f - 1/w) / abs(1/w_f - 1/z_c), w = the point's depth "
      "(camera-frame z), z_c = the marker centre's depth; r_px stays per frame",
      Scope::kSession, Stage::kOptics, false,
      {withStart(withDefault(num("focus_m", "m", 0.0, 1000.0, 0.0, 1e-6, "the focus distance w_f (0: off)"),
                             Default::kFromLens),
                 0.3)});
  add("gaussian_blur", "lens aberrations, diffraction, sensor cross-talk, demosaicing",
      "an extra Gaussian convolved with the optical PSF; profiles get soft tails", Scope::kSession, Stage::kOptics,
      false, {withStart(num("sigma_px", "px", 0.0, 10.0, 0.0, 1e-4, "the Gaussian's standard deviation"), 0.3)});
  add("vignetting", "light fall-off towards the image corners",
      "a smooth multiplicative field over the image; levels vary around the marker", Scope::kSession,
      Stage::kSensor, false,
      {num("k1", "", -1.0, 1.0, 0.0, 1e-5,
           "gain 1 + k1 rho^2 + k2 rho^4, rho = distance from (cx, cy) over half the image diagonal: the rho^2 term"),
       withDefault(num("k2", "", -1.0, 1.0, 0.0, 1e-5, "the gain's rho^4 term"), Default::kValue, 0.0),
       withDefault(num("cx", "px", -1e5, 1e5, 0.0, 1e-2, "the field's centre, x (fitted: the centre is not assumed)"),
                   Default::kPrincipalPointX),
       withDefault(num("cy", "px", -1e5, 1e5, 0.0, 1e-2, "the field's centre, y"), Default::kPrincipalPointY)});
  add("exposure_offset",
      "the effective exposure is longer (or shorter) than the reported one by a constant (shutter or readout "
      "overhead)",
      "the light is integrated from timestamp_ns for reported + offset_us, so motion length is not proportional to "
      "the reported exposure",
      Scope::kSession, Stage::kSensor, false,
      {num("offset_us", "us", -1e5, 1e5, 0.0, 1e-2, "effective minus reported exposure (fitted with --motion exposure)")});
  add("response_curve", "the camera's non-linear response (gamma)",
      "output = f(linear signal); edge profiles become asymmetric", Scope::kSession, Stage::kCamera, false,
      {num("gamma", "", 0.2, 5.0, 1.0, 1e-5, "output = fs (x / fs)^(1/gamma), fs = 2^bit_depth - 1 (1: linear)")});
  return v;
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

std::vector<std::string> EffectSpec::jsonKeys() const {
  std::vector<std::string> keys;
  for (const auto& p : params)
    if (std::find(keys.begin(), keys.end(), p.json) == keys.end()) keys.push_back(p.json);
  return keys;
}

int EffectSpec::paramIndex(const std::string& n) const {
  for (size_t i = 0; i < params.size(); ++i)
    if (params[i].name == n) return static_cast<int>(i);
  return -1;
}

Vocabulary::Vocabulary() : effects_(builtIn()) {}

Vocabulary& Vocabulary::instance() {
  static Vocabulary v;
  return v;
}

const EffectSpec* Vocabulary::find(const std::string& name) const {
  for (const auto& e : effects_)
    if (e.name == name) return &e;
  return nullptr;
}

Status checkSpec(const EffectSpec& spec) {
  if (spec.name.empty()) return invalidArgument("an effect needs a name");
  for (char c : spec.name)
    if (!(std::islower(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_'))
      return invalidArgument("effect \"" + spec.name + "\": a name is lower case letters, digits and _");
  for (const auto& p : spec.params) {
    const std::string at = "effect \"" + spec.name + "\" parameter \"" + p.name + "\"";
    if (p.name.empty() || p.json.empty()) return invalidArgument(at + ": needs a name and a JSON key");
    if (!(p.lower <= p.neutral && p.neutral <= p.upper))
      return invalidArgument(at + ": neutral value " + fmt(p.neutral) + " outside [" + fmt(p.lower) + ", " +
                             fmt(p.upper) + "]");
    if (!(p.step > 0)) return invalidArgument(at + ": step must be > 0");
    if (p.start && !(p.lower <= *p.start && *p.start <= p.upper))
      return invalidArgument(at + ": start outside its bounds");
  }
  // A list key's indices are 0..n-1, each once.
  for (const auto& key : spec.jsonKeys()) {
    std::vector<int> idx;
    for (const auto& p : spec.params)
      if (p.json == key) idx.push_back(p.jsonIndex);
    if (idx.size() == 1 && idx[0] == -1) continue;
    std::sort(idx.begin(), idx.end());
    for (size_t i = 0; i < idx.size(); ++i)
      if (idx[i] != static_cast<int>(i))
        return invalidArgument("effect \"" + spec.name + "\" key \"" + key + "\": list indices must be 0.." +
                               std::to_string(idx.size() - 1) + ", each once");
  }
  return Status::ok();
}

Status Vocabulary::add(EffectSpec spec) {
  BM_RETURN_IF_ERROR(checkSpec(spec));
  if (find(spec.name)) return invalidArgument("effect \"" + spec.name + "\" is already in the vocabulary");
  spec.plugin = true;
  effects_.push_back(std::move(spec));
  return Status::ok();
}

std::vector<std::string> Vocabulary::names() const {
  std::vector<std::string> out;
  for (const auto& e : effects_) out.push_back(e.name);
  return out;
}

std::vector<std::string> Vocabulary::baseNames() const {
  std::vector<std::string> out;
  for (const auto& e : effects_)
    if (e.base) out.push_back(e.name);
  return out;
}

std::vector<std::string> Vocabulary::beyondBaseNames() const {
  std::vector<std::string> out;
  for (const auto& e : effects_)
    if (!e.base) out.push_back(e.name);
  return out;
}

std::string Vocabulary::beyondBaseList() const {
  std::string out;
  for (const auto& n : beyondBaseNames()) out += (out.empty() ? "" : ", ") + n;
  return out;
}

nlohmann::ordered_json paramsToJson(const EffectSpec& spec, const std::vector<double>& values,
                                    const std::string& suffix) {
  using J = nlohmann::ordered_json;
  J j = J::object();
  auto value = [](double v) { return std::isfinite(v) ? J(v) : J(); };
  for (size_t i = 0; i < spec.params.size() && i < values.size(); ++i) {
    const Param& p = spec.params[i];
    const std::string key = p.json + suffix;
    if (p.jsonIndex < 0) {
      j[key] = value(values[i]);
    } else {
      if (!j.contains(key)) j[key] = J::array();
      J& list = j[key];
      while (static_cast<int>(list.size()) <= p.jsonIndex) list.push_back(nullptr);
      list[static_cast<size_t>(p.jsonIndex)] = value(values[i]);
    }
  }
  return j;
}

Expected<std::vector<double>> paramsFromJson(const EffectSpec& spec, const nlohmann::json& j, const std::string& where,
                                             bool defaults, std::optional<PrincipalPoint> principal) {
  if (!j.is_object()) return invalidArgument(where + ": expected a mapping of " + spec.name + "'s parameters");
  const auto keys = spec.jsonKeys();
  for (const auto& [key, v] : j.items()) {
    bool known = std::find(keys.begin(), keys.end(), key) != keys.end();
    bool sigma = false;
    for (const auto& k : keys) sigma = sigma || key == k + "_sigma";
    if (!known && !sigma) {
      std::string list;
      for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
      return invalidArgument(where + "." + key + ": unknown parameter of " + spec.name +
                             (list.empty() ? " (it has none)" : " (known: " + list + ")"));
    }
  }
  std::vector<double> out;
  for (const auto& p : spec.params) {
    const std::string at = where + "." + p.json + (p.jsonIndex >= 0 ? "[" + std::to_string(p.jsonIndex) + "]" : "");
    const nlohmann::json* value = nullptr;
    if (j.contains(p.json)) {
      const auto& v = j.at(p.json);
      if (p.jsonIndex < 0) {
        value = &v;
      } else {
        const size_t n = static_cast<size_t>(std::count_if(spec.params.begin(), spec.params.end(),
                                                           [&](const Param& q) { return q.json == p.json; }));
        if (!v.is_array() || v.size() != n)
          return invalidArgument(where + "." + p.json + ": expected a list of " + std::to_string(n) + " numbers");
        value = &v.at(static_cast<size_t>(p.jsonIndex));
      }
    }
    double x = 0;
    if (value) {
      if (!value->is_number()) return invalidArgument(at + ": must be a number");
      x = value->get<double>();
      if (!std::isfinite(x)) return invalidArgument(at + ": must be finite");
      if (x < p.lower || x > p.upper)
        return invalidArgument(at + ": " + fmt(x) + " is outside [" + fmt(p.lower) + ", " + fmt(p.upper) + "]" +
                               (p.unit.empty() ? "" : " " + p.unit));
    } else if (defaults && p.byDefault == Default::kValue) {
      x = p.fallback;
    } else if (defaults && principal && p.byDefault == Default::kPrincipalPointX) {
      x = principal->cx;
    } else if (defaults && principal && p.byDefault == Default::kPrincipalPointY) {
      x = principal->cy;
    } else {
      return invalidArgument(at + ": missing");
    }
    out.push_back(x);
  }
  return out;
}

std::string describe(const EffectSpec& spec) {
  std::ostringstream o;
  o << spec.name << " (" << scopeName(spec.scope) << ", " << stageName(spec.stage) << "; "
    << (spec.base ? "base model" : spec.plugin ? "a plugin's" : "beyond the base model") << "): " << spec.cause
    << ".\n    " << spec.does << ".\n";
  for (const auto& p : spec.params) {
    o << "    " << p.json;
    if (p.jsonIndex >= 0) o << "[" << p.jsonIndex << "] (" << p.name << ")";
    o << ": " << fmt(p.lower) << ".." << fmt(p.upper) << (p.unit.empty() ? "" : " " + p.unit) << ", neutral "
      << fmt(p.neutral);
    switch (p.byDefault) {
      case Default::kRequired: break;
      case Default::kValue: o << ", default " << fmt(p.fallback); break;
      case Default::kPrincipalPointX: o << ", default the principal point's x"; break;
      case Default::kPrincipalPointY: o << ", default the principal point's y"; break;
      case Default::kFromLens: o << ", default (a scene) the lens's focus distance"; break;
    }
    o << ": " << p.meaning << "\n";
  }
  return o.str();
}

std::string describeAll() {
  std::string out;
  for (const auto& e : Vocabulary::instance().effects()) out += describe(e);
  return out;
}

const char* scopeName(Scope s) { return s == Scope::kFrame ? "frame" : "session"; }

const char* stageName(Stage s) {
  switch (s) {
    case Stage::kGeometry: return "geometry";
    case Stage::kOptics: return "optics";
    case Stage::kSensor: return "sensor";
    case Stage::kCamera: return "camera";
  }
  return "?";
}

}  // namespace blurmatch::vocab

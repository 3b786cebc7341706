#include "hw_sim/effects.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "config/effect_vocabulary.h"

namespace blurmatch::hwsim {

using nlohmann::json;

namespace {

// hw_sim's own effect, outside the vocabulary (docs/effects.md: what the
// model cannot explain, and the tutorial's plugin).
const vocab::EffectSpec& crosstalkSpec() {
  static const vocab::EffectSpec spec = [] {
    vocab::EffectSpec e;
    e.name = "sensor_crosstalk";
    e.cause = "charge leaking to the right-hand neighbour pixel";
    e.does = "a fraction of each pixel's signal moves one pixel to the right";
    e.stage = vocab::Stage::kSensor;
    vocab::Param f;
    f.name = f.json = "fraction";
    f.lower = 0.0, f.upper = 0.5;
    e.params = {f};
    return e;
  }();
  return spec;
}

// The description hw_sim renders `name` by: the vocabulary's (beyond the base
// model), or its own sensor_crosstalk; null otherwise.
const vocab::EffectSpec* renderedSpec(const std::string& name) {
  if (name == crosstalkSpec().name) return &crosstalkSpec();
  const vocab::EffectSpec* e = vocab::Vocabulary::instance().find(name);
  return e && !e->base && !e->plugin ? e : nullptr;
}

std::string effectNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// One effect's parameters at `p` by its description: NaN for an optional one
// left out (a principal point, the lens's focus).
Expected<std::vector<double>> parseParams(const KeyTree& t, const json& q, const std::string& p,
                                          const vocab::EffectSpec& spec) {
  using R = KeyTree::Range;
  BM_RETURN_IF_ERROR(t.checkObject(q, p, spec.jsonKeys()));
  std::vector<double> out(spec.params.size(), std::nan(""));
  std::map<std::string, std::vector<double>> lists;
  for (size_t k = 0; k < spec.params.size(); ++k) {
    const vocab::Param& a = spec.params[k];
    const R range{a.lower, a.upper};
    if (a.jsonIndex >= 0) {
      if (!lists.count(a.json)) {
        const size_t n = static_cast<size_t>(std::count_if(spec.params.begin(), spec.params.end(),
                                                           [&](const vocab::Param& b) { return b.json == a.json; }));
        BM_ASSIGN_OR_RETURN(lists[a.json], t.vector(q, p, a.json, n, std::nullopt));
      }
      const double v = lists[a.json][static_cast<size_t>(a.jsonIndex)];
      if (v < a.lower || v > a.upper)
        return t.error(p + "." + a.json + "[" + std::to_string(a.jsonIndex) + "]",
                       "must be within [" + effectNumber(a.lower) + ", " + effectNumber(a.upper) + "] (" + a.name + ", got " + effectNumber(v) +
                           ")");
      out[k] = v;
    } else if (a.byDefault == vocab::Default::kRequired) {
      BM_ASSIGN_OR_RETURN(out[k], t.number(q, p, a.json, std::nullopt, range));
    } else if (a.byDefault == vocab::Default::kValue) {
      BM_ASSIGN_OR_RETURN(out[k], t.number(q, p, a.json, a.fallback, range));
    } else {
      BM_ASSIGN_OR_RETURN(auto v, t.optionalNumber(q, p, a.json, range));
      if (v) out[k] = *v;
    }
  }
  return out;
}

std::optional<double> given(double v) { return std::isnan(v) ? std::nullopt : std::optional<double>(v); }

}  // namespace

std::vector<std::string> knownEffectNames() {
  std::vector<std::string> names;
  for (const auto& e : vocab::Vocabulary::instance().effects())
    if (renderedSpec(e.name)) names.push_back(e.name);
  names.push_back(crosstalkSpec().name);
  return names;
}

json EffectSet::toJson() const {
  json j = json::object();
  if (defocusGradient) {
    j["defocus_gradient"] = json::object();
    if (defocusFocusM) j["defocus_gradient"]["focus_m"] = *defocusFocusM;
  }
  if (gaussianSigmaPx) j["gaussian_blur"] = {{"sigma_px", *gaussianSigmaPx}};
  if (lensDistortion) j["lens_distortion"] = {{"coeffs", *lensDistortion}};
  if (vignetting) {
    json v = {{"k1", vignetting->k1}, {"k2", vignetting->k2}};
    if (vignetting->cx) v["cx"] = *vignetting->cx;
    if (vignetting->cy) v["cy"] = *vignetting->cy;
    j["vignetting"] = v;
  }
  if (crosstalkFraction) j["sensor_crosstalk"] = {{"fraction", *crosstalkFraction}};
  if (exposureOffsetUs) j["exposure_offset"] = {{"offset_us", *exposureOffsetUs}};
  if (responseGamma) j["response_curve"] = {{"gamma", *responseGamma}};
  return j;
}

EffectSet EffectSet::mergedWith(const EffectSet& o) const {
  EffectSet m = *this;
  if (o.responseGamma) m.responseGamma = o.responseGamma;
  if (o.vignetting) m.vignetting = o.vignetting;
  if (o.defocusGradient) {
    m.defocusGradient = true;
    m.defocusFocusM = o.defocusFocusM ? o.defocusFocusM : defocusFocusM;
  }
  if (o.gaussianSigmaPx) m.gaussianSigmaPx = o.gaussianSigmaPx;
  if (o.lensDistortion) m.lensDistortion = o.lensDistortion;
  if (o.exposureOffsetUs) m.exposureOffsetUs = o.exposureOffsetUs;
  if (o.crosstalkFraction) m.crosstalkFraction = o.crosstalkFraction;
  return m;
}

Expected<EffectSet> parseEffects(const KeyTree& t, const json& obj, const std::string& path) {
  EffectSet e;
  if (obj.is_null()) return e;
  if (!obj.is_object()) return t.error(path, "must be a mapping of effect names to their parameters");
  for (const auto& [name, params] : obj.items()) {
    const std::string p = KeyTree::join(path, name);
    const json& q = params.is_null() ? json::object() : params;
    const vocab::EffectSpec* base = vocab::Vocabulary::instance().find(name);
    if (base && base->base)
      return t.error(p, "is part of the base model, not an effect (give r_px, l_px, theta_rad per frame)");
    const vocab::EffectSpec* spec = renderedSpec(name);
    if (!spec) {
      std::string list;
      for (const auto& n : knownEffectNames()) list += (list.empty() ? "" : ", ") + n;
      return t.error(p, "unknown effect (known: " + list + ")");
    }
    BM_ASSIGN_OR_RETURN(const std::vector<double> v, parseParams(t, q, p, *spec));
    // Each rendered effect's parameters, in the order of its description.
    if (name == "response_curve") {
      e.responseGamma = v[0];
    } else if (name == "vignetting") {
      e.vignetting = VignettingSpec{v[0], v[1], given(v[2]), given(v[3])};
    } else if (name == "defocus_gradient") {
      e.defocusGradient = true;
      e.defocusFocusM = given(v[0]);
      if (e.defocusFocusM && !(*e.defocusFocusM > 0.0)) return t.error(p + ".focus_m", "must be > 0 (got 0)");
    } else if (name == "gaussian_blur") {
      e.gaussianSigmaPx = v[0];
    } else if (name == "lens_distortion") {
      e.lensDistortion = std::array<double, 5>{v[0], v[1], v[2], v[3], v[4]};
    } else if (name == "exposure_offset") {
      e.exposureOffsetUs = v[0];
    } else if (name == "sensor_crosstalk") {
      e.crosstalkFraction = v[0];
    } else {
      return t.error(p, "is in the vocabulary but hw_sim cannot render it yet");
    }
  }
  return e;
}

}  // namespace blurmatch::hwsim

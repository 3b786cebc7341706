#include "hw_sim/effects.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <sstream>

#include "config/effect_vocabulary.h"

namespace blurmatch::hwsim {

using nlohmann::json;

namespace {

std::string effectNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// One effect's parameters at `p` by its description: NaN for an optional one
// left out (a principal point, the lens's focus).
Expected<SimParams> parseParams(const KeyTree& t, const json& q, const std::string& p, const vocab::EffectSpec& spec) {
  using R = KeyTree::Range;
  BM_RETURN_IF_ERROR(t.checkObject(q, p, spec.jsonKeys()));
  SimParams out(spec.params.size(), std::nan(""));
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

// The effect's values in their JSON form, optional ones left out omitted.
json valuesToJson(const vocab::EffectSpec& spec, const SimParams& values) {
  json j = json::object();
  for (size_t i = 0; i < spec.params.size() && i < values.size(); ++i) {
    const vocab::Param& a = spec.params[i];
    if (a.jsonIndex < 0) {
      if (!std::isnan(values[i])) j[a.json] = values[i];
      continue;
    }
    json& list = j[a.json];
    if (!list.is_array()) list = json::array();
    while (static_cast<int>(list.size()) <= a.jsonIndex) list.push_back(nullptr);
    list[static_cast<size_t>(a.jsonIndex)] = values[i];
  }
  return j;
}

}  // namespace

std::vector<std::string> knownEffectNames() { return SimEffectRegistry::instance().names(); }

const SimParams* EffectSet::find(const std::string& name) const {
  for (const auto& e : effects_)
    if (e.effect->name() == name) return &e.params;
  return nullptr;
}

void EffectSet::set(const SimEffect* effect, SimParams params) {
  for (auto& e : effects_)
    if (e.effect == effect) {
      e.params = std::move(params);
      return;
    }
  const auto& reg = SimEffectRegistry::instance();
  auto at = std::find_if(effects_.begin(), effects_.end(),
                         [&](const ActiveEffect& e) { return reg.order(e.effect) > reg.order(effect); });
  effects_.insert(at, ActiveEffect{effect, std::move(params)});
}

Status EffectSet::set(const std::string& name, SimParams params) {
  const SimEffect* effect = SimEffectRegistry::instance().find(name);
  if (effect == nullptr) return invalidArgument("no simulator effect is named '" + name + "'");
  if (const vocab::EffectSpec* spec = effect->spec(); spec != nullptr && spec->params.size() != params.size())
    return invalidArgument("effect " + name + ": " + std::to_string(params.size()) + " values, it has " +
                           std::to_string(spec->params.size()) + " parameters");
  if (const auto bad = effect->checkParams(params)) return invalidArgument("effects." + name + "." + bad->param + ": " + bad->message);
  set(effect, std::move(params));
  return Status::ok();
}

json EffectSet::toJson() const {
  json j = json::object();
  for (const auto& e : effects_) j[e.effect->name()] = valuesToJson(*e.effect->spec(), e.params);
  return j;
}

EffectSet EffectSet::mergedWith(const EffectSet& o) const {
  EffectSet m = *this;
  for (const auto& e : o.effects_) {
    SimParams v = e.params;
    if (const SimParams* mine = find(e.effect->name())) {
      const auto& params = e.effect->spec()->params;
      for (size_t k = 0; k < v.size() && k < params.size(); ++k)
        if (std::isnan(v[k]) && params[k].byDefault == vocab::Default::kFromLens) v[k] = (*mine)[k];
    }
    m.set(e.effect, std::move(v));
  }
  return m;
}

EffectSet EffectSet::withDefaults(const std::function<double(vocab::Default)>& value) const {
  EffectSet r = *this;
  for (auto& e : r.effects_) {
    const auto& params = e.effect->spec()->params;
    for (size_t k = 0; k < e.params.size() && k < params.size(); ++k)
      if (std::isnan(e.params[k])) e.params[k] = value(params[k].byDefault);
  }
  return r;
}

EffectSet EffectSet::withPrincipalPoint(double cx, double cy) const {
  return withDefaults([&](vocab::Default d) {
    return d == vocab::Default::kPrincipalPointX ? cx : d == vocab::Default::kPrincipalPointY ? cy : std::nan("");
  });
}

EffectSet EffectSet::withLensFocus(double focusM) const {
  return withDefaults([&](vocab::Default d) { return d == vocab::Default::kFromLens ? focusM : std::nan(""); });
}

std::optional<std::string> EffectSet::missingFromLens() const {
  for (const auto& e : effects_) {
    const auto& params = e.effect->spec()->params;
    for (size_t k = 0; k < e.params.size() && k < params.size(); ++k)
      if (std::isnan(e.params[k]) && params[k].byDefault == vocab::Default::kFromLens)
        return "effects." + e.effect->name() + "." + params[k].json;
  }
  return std::nullopt;
}

void EffectSet::applyLens(std::array<double, 5>& distortion) const {
  for (const auto& e : effects_) e.effect->lens(e.params, distortion);
}

SimPsf EffectSet::psf() const {
  SimPsf p;
  for (const auto& e : effects_) e.effect->psf(e.params, p);
  return p;
}

double EffectSet::effectiveExposureUs(double reportedUs) const {
  double us = reportedUs;
  for (const auto& e : effects_) us = e.effect->exposureUs(e.params, us);
  return us;
}

std::optional<std::string> EffectSet::checkFrame(const SimFrameFacts& facts) const {
  for (const auto& e : effects_)
    if (auto m = e.effect->checkFrame(e.params, facts)) return m;
  return std::nullopt;
}

Expected<EffectSet> parseEffects(const KeyTree& t, const json& obj, const std::string& path) {
  EffectSet e;
  if (obj.is_null()) return e;
  if (!obj.is_object()) return t.error(path, "must be a mapping of effect names to their parameters");
  const auto& registry = SimEffectRegistry::instance();
  for (const auto& [name, params] : obj.items()) {
    const std::string p = KeyTree::join(path, name);
    const json& q = params.is_null() ? json::object() : params;
    const vocab::EffectSpec* described = vocab::Vocabulary::instance().find(name);
    if (described && described->base)
      return t.error(p, "is part of the base model, not an effect (give r_px, l_px, theta_rad per frame)");
    const SimEffect* effect = registry.find(name);
    if (!effect) {
      std::string list;
      for (const auto& n : knownEffectNames()) list += (list.empty() ? "" : ", ") + n;
      if (described)
        return t.error(p, "is in the vocabulary but hw_sim has no simulator side for it (a plugin's effect needs "
                          "BLURMATCH_PLUGIN_SIM_EFFECT to be rendered; hw_sim renders: " + list + ")");
      return t.error(p, "unknown effect (known: " + list + ")");
    }
    BM_ASSIGN_OR_RETURN(SimParams v, parseParams(t, q, p, *effect->spec()));
    if (auto bad = effect->checkParams(v)) return t.error(p + "." + bad->param, bad->message);
    e.set(effect, std::move(v));
  }
  return e;
}

}  // namespace blurmatch::hwsim

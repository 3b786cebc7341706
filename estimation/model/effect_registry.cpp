#include "estimation/model/effect.h"

#include <sstream>

namespace blurmatch::estimation::model {

std::vector<std::vector<double>> Effect::starts(double) const { return {startValues(*this)}; }

EffectRegistry& EffectRegistry::instance() {
  static EffectRegistry registry;
  return registry;
}

bool EffectRegistry::add(const std::string& name, EffectFactory factory) {
  return factories_.emplace(name, std::move(factory)).second;
}

Expected<std::unique_ptr<Effect>> EffectRegistry::make(const std::string& name) const {
  const auto it = factories_.find(name);
  if (it == factories_.end()) {
    std::ostringstream known;
    for (const auto& [n, f] : factories_) known << (known.tellp() > 0 ? ", " : "") << n;
    return notFound("effect \"" + name + "\" is not known (known: " + known.str() + ")");
  }
  return it->second();
}

std::vector<std::string> EffectRegistry::names() const {
  std::vector<std::string> out;
  for (const auto& [n, f] : factories_) out.push_back(n);
  return out;
}

const std::vector<std::string>& baseEffectNames() {
  static const std::vector<std::string> names = {"defocus", "motion", "pixel_aperture", "photometry"};
  return names;
}

nlohmann::json paramsToJson(const Effect& effect, const std::vector<double>& values) {
  nlohmann::json j = nlohmann::json::object();
  const auto specs = effect.params();
  for (size_t i = 0; i < specs.size() && i < values.size(); ++i) j[specs[i].name] = values[i];
  return j;
}

Expected<std::vector<double>> paramsFromJson(const Effect& effect, const nlohmann::json& j) {
  if (!j.is_object()) return invalidArgument(effect.name() + ": expected an object of parameters");
  const auto specs = effect.params();
  std::vector<double> out;
  for (const auto& s : specs) {
    if (!j.contains(s.name) || !j[s.name].is_number())
      return invalidArgument(effect.name() + "." + s.name + ": missing or not a number");
    out.push_back(j[s.name].get<double>());
  }
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (const auto& s : specs) known = known || s.name == key || s.name + "_sigma" == key;
    if (!known) return invalidArgument(effect.name() + "." + key + ": unknown parameter");
  }
  return out;
}

std::vector<double> startValues(const Effect& effect) {
  std::vector<double> out;
  for (const auto& s : effect.params()) out.push_back(std::isnan(s.initial) ? s.neutral : s.initial);
  return out;
}

}  // namespace blurmatch::estimation::model

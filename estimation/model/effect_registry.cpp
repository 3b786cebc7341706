#include "estimation/model/effect.h"

#include <sstream>

#include "config/effect_gain.h"
#include "config/log.h"

namespace blurmatch::estimation::model {

std::vector<std::vector<double>> Effect::starts(const StartContext&) const { return {startValues(*this)}; }

vocab::EffectSpec Effect::spec() const {
  if (const vocab::EffectSpec* s = vocab::Vocabulary::instance().find(name())) return *s;
  vocab::EffectSpec none;
  none.name = name();
  none.does = "(not in the vocabulary: a plugin must describe it in spec())";
  return none;
}

const vocab::EffectSpec& Effect::vocabulary() const {
  std::call_once(once_, [this] { spec_ = spec(); });
  return spec_;
}

const std::vector<ParamSpec>& Effect::params() const { return vocabulary().params; }

EffectRegistry& EffectRegistry::instance() {
  static EffectRegistry registry;
  return registry;
}

bool EffectRegistry::add(const std::string& name, EffectFactory factory) {
  auto& vocabulary = vocab::Vocabulary::instance();
  if (!vocabulary.find(name)) {
    // A plugin's effect: its description joins the vocabulary.
    const vocab::EffectSpec spec = factory()->spec();
    if (spec.name != name) {
      BM_LOG(Diagnose, Error) << "effect \"" << name << "\" is not in the vocabulary and describes no spec() of its own";
      return false;
    }
    if (Status s = vocabulary.add(spec); !s.isOk()) {
      BM_LOG(Diagnose, Error) << "effect \"" << name << "\" not registered: " << s.message();
      return false;
    }
  }
  std::shared_ptr<const Effect> effect = factory();
  if (!factories_.emplace(name, std::move(factory)).second) return false;
  // Its gain hook, for the readers that judge a gain field without naming the
  // effect (config/effect_gain.h).
  if (effect->hooks() & Effect::kGainHook)
    vocab::setEffectGain(name, [effect](const std::vector<double>& values, const vocab::GainFrame& frame, double x,
                                        double y) {
      PixelContext c;
      c.u = x, c.v = y, c.width = frame.width, c.height = frame.height, c.cx = frame.cx, c.cy = frame.cy;
      double value = 1.0;
      effect->gain(values.data(), c, value);
      return value;
    });
  return true;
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

std::vector<std::string> baseEffectNames() { return vocab::Vocabulary::instance().baseNames(); }

nlohmann::ordered_json paramsToJson(const Effect& effect, const std::vector<double>& values) {
  return vocab::paramsToJson(effect.vocabulary(), values);
}

Expected<std::vector<double>> paramsFromJson(const Effect& effect, const nlohmann::json& j) {
  return vocab::paramsFromJson(effect.vocabulary(), j, effect.name());
}

std::vector<double> startValues(const Effect& effect) {
  std::vector<double> out;
  for (const auto& s : effect.params()) out.push_back(s.startValue());
  return out;
}

}  // namespace blurmatch::estimation::model

#include "hw_sim/effects/sim_effect.h"

#include <algorithm>

#include "config/log.h"

namespace blurmatch::hwsim {

SimEffect::~SimEffect() = default;

const vocab::EffectSpec* SimEffect::spec() const { return vocab::Vocabulary::instance().find(name()); }

SimEffectRegistry& SimEffectRegistry::instance() {
  static SimEffectRegistry r;
  return r;
}

Status SimEffectRegistry::add(std::unique_ptr<SimEffect> effect) {
  if (!effect) return invalidArgument("a simulator effect is missing");
  const std::string name = effect->name();
  if (find(name)) return invalidArgument("simulator effect \"" + name + "\" is already registered");
  const vocab::EffectSpec* spec = effect->spec();
  if (!spec)
    return invalidArgument("simulator effect \"" + name +
                           "\" has no description: the vocabulary lacks it (register its model side first) and it "
                           "brings none of its own (spec())");
  if (spec->base) return invalidArgument("simulator effect \"" + name + "\": part of the base model, not an effect");
  BM_RETURN_IF_ERROR(vocab::checkSpec(*spec));
  effects_.push_back(std::move(effect));
  return Status::ok();
}

const SimEffect* SimEffectRegistry::find(const std::string& name) const {
  for (const auto& e : effects_)
    if (e->name() == name) return e.get();
  return nullptr;
}

int SimEffectRegistry::order(const SimEffect* effect) const {
  // The vocabulary's order of image formation first, then the rest as registered.
  const auto& vocabulary = vocab::Vocabulary::instance().effects();
  for (size_t i = 0; i < vocabulary.size(); ++i)
    if (vocabulary[i].name == effect->name() && !vocabulary[i].plugin) return static_cast<int>(i);
  for (size_t i = 0; i < effects_.size(); ++i)
    if (effects_[i].get() == effect) return static_cast<int>(vocabulary.size() + i);
  return -1;
}

std::vector<std::string> SimEffectRegistry::names() const {
  std::vector<const SimEffect*> sorted;
  for (const auto& e : effects_) sorted.push_back(e.get());
  std::stable_sort(sorted.begin(), sorted.end(),
                   [&](const SimEffect* a, const SimEffect* b) { return order(a) < order(b); });
  std::vector<std::string> out;
  for (const auto* e : sorted) out.push_back(e->name());
  return out;
}

bool registerSimEffect(std::unique_ptr<SimEffect> effect) {
  const std::string name = effect ? effect->name() : "?";
  Status s = SimEffectRegistry::instance().add(std::move(effect));
  if (!s.isOk()) {
    BM_LOG(Sim, Error) << "hw_sim effect " << name << " not registered: " << s.message();
  }
  return s.isOk();
}

}  // namespace blurmatch::hwsim

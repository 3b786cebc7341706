#include "estimation/model/forward_model.h"

#include <algorithm>
#include <set>

namespace blurmatch::estimation::model {

Expected<ForwardModel> ForwardModel::create(const std::vector<std::string>& extra) {
  ForwardModel m;
  std::vector<std::string> all = baseEffectNames();
  std::set<std::string> seen(all.begin(), all.end());
  for (const auto& name : extra) {
    if (!seen.insert(name).second) return invalidArgument("effect \"" + name + "\" is listed twice");
    all.push_back(name);
  }
  if (all.size() > 32) return invalidArgument("at most 32 effects in one model");
  for (const auto& name : all) {
    BM_ASSIGN_OR_RETURN(auto effect, EffectRegistry::instance().make(name));
    const int n = static_cast<int>(effect->params().size());
    if (effect->scope() == Scope::kFrame && n > 0) {
      m.frameOffset_.push_back(m.frameCount_);
      m.sessionBlock_.push_back(-1);
      m.frameCount_ += n;
    } else if (n > 0) {
      m.frameOffset_.push_back(-1);
      m.sessionBlock_.push_back(m.sessionBlocks_++);
    } else {
      m.frameOffset_.push_back(-1);
      m.sessionBlock_.push_back(-1);
    }
    m.effects_.push_back(std::shared_ptr<const Effect>(std::move(effect)));
  }
  return m;
}

std::vector<std::string> ForwardModel::names() const {
  std::vector<std::string> out;
  for (const auto& e : effects_) out.push_back(e->name());
  return out;
}

int ForwardModel::effectIndex(const std::string& name) const {
  for (size_t i = 0; i < effects_.size(); ++i)
    if (effects_[i]->name() == name) return static_cast<int>(i);
  return -1;
}

}  // namespace blurmatch::estimation::model

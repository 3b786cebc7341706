#include "config/effect_gain.h"

#include <map>
#include <mutex>

namespace blurmatch::vocab {
namespace {

struct Gains {
  std::mutex mutex;
  std::map<std::string, EffectGain> byName;
};

Gains& gains() {
  static Gains g;
  return g;
}

}  // namespace

void setEffectGain(const std::string& effect, EffectGain gain) {
  Gains& g = gains();
  std::lock_guard<std::mutex> lock(g.mutex);
  g.byName[effect] = std::move(gain);
}

EffectGain effectGain(const std::string& effect) {
  Gains& g = gains();
  std::lock_guard<std::mutex> lock(g.mutex);
  const auto it = g.byName.find(effect);
  return it == g.byName.end() ? EffectGain() : it->second;
}

}  // namespace blurmatch::vocab

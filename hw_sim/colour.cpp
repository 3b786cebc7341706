#include "hw_sim/colour.h"

namespace blurmatch::hwsim {

bool isColourEffect(const SimEffect* effect) { return dynamic_cast<const ColourSimEffect*>(effect) != nullptr; }

ChannelOptics channelOptics(const EffectSet& effects, Channel c) {
  ChannelOptics o;
  for (const auto& e : effects.effects())
    if (const auto* colour = dynamic_cast<const ColourSimEffect*>(e.effect)) colour->channel(e.params, c, o);
  return o;
}

}  // namespace blurmatch::hwsim

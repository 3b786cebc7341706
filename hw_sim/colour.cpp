#include "hw_sim/colour.h"

namespace blurmatch::hwsim {

int bayerChannelAt(BayerPattern pattern, int x, int y) {
  // Row by row, the top-left 2 x 2 block: [y & 1][x & 1].
  static constexpr int kRG[2][2] = {{0, 1}, {1, 2}};
  static constexpr int kGR[2][2] = {{1, 0}, {2, 1}};
  static constexpr int kGB[2][2] = {{1, 2}, {0, 1}};
  static constexpr int kBG[2][2] = {{2, 1}, {1, 0}};
  const int r = y & 1, c = x & 1;
  switch (pattern) {
    case BayerPattern::kRG: return kRG[r][c];
    case BayerPattern::kGR: return kGR[r][c];
    case BayerPattern::kGB: return kGB[r][c];
    case BayerPattern::kBG: return kBG[r][c];
    case BayerPattern::kNone: break;
  }
  return 1;
}

bool isColourEffect(const SimEffect* effect) { return dynamic_cast<const ColourSimEffect*>(effect) != nullptr; }

ChannelOptics channelOptics(const EffectSet& effects, Channel c) {
  ChannelOptics o;
  for (const auto& e : effects.effects())
    if (const auto* colour = dynamic_cast<const ColourSimEffect*>(e.effect)) colour->channel(e.params, c, o);
  return o;
}

}  // namespace blurmatch::hwsim

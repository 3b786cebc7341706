// hw_sim in colour (docs/hw_sim.md, "Colour cameras"): the colour filter
// array's pattern, each channel's optics from a frame's effects, and the
// marker's colours.
#pragma once

#include <array>

#include "config/config.h"
#include "hw_sim/effects.h"
#include "hw_sim/effects/colour_effect.h"

namespace blurmatch::hwsim {

// The channel (0 R, 1 G, 2 B) a Bayer pattern puts at pixel (x, y): the
// pattern names the top-left 2 x 2 block row by row (BayerRG: R G / G B).
// kNone: G (a monochrome sensor sees the green channel's image).
int bayerChannelAt(BayerPattern pattern, int x, int y);

// Channel c's optics from every colour effect of `effects` (effects/colour_effect.h).
ChannelOptics channelOptics(const EffectSet& effects, Channel c);

// Whether `effects` holds a colour effect (chromatic_aberration, white_balance).
bool isColourEffect(const SimEffect* effect);

// Per channel R, G, B.
using Rgb = std::array<double, 3>;

}  // namespace blurmatch::hwsim

// hw_sim in colour (docs/hw_sim.md, "Colour cameras"): the colour filter
// array's pattern, each channel's optics from a frame's effects, and the
// marker's colours.
#pragma once

#include <array>

#include "config/bayer.h"
#include "config/config.h"
#include "hw_sim/effects.h"
#include "hw_sim/effects/colour_effect.h"

namespace blurmatch::hwsim {

// Channel c's optics from every colour effect of `effects` (effects/colour_effect.h).
ChannelOptics channelOptics(const EffectSet& effects, Channel c);

// Whether `effects` holds a colour effect (chromatic_aberration, white_balance).
bool isColourEffect(const SimEffect* effect);

// Per channel R, G, B.
using Rgb = std::array<double, 3>;

}  // namespace blurmatch::hwsim

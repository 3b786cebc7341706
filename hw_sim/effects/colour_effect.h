// hw_sim's colour effects (docs/effects.md, "Colour cameras"): what an effect
// does to one colour channel of a colour camera's frame. A colour effect is a
// SimEffect that also derives from ColourSimEffect; the renderer asks each
// effect of a colour frame for its channel optics (dynamic_cast, so the
// SimEffect interface a plugin builds against is unchanged).
#pragma once

#include "hw_sim/effects/sim_effect.h"

namespace blurmatch::hwsim {

// The colour channels, in the order R, G, B (an index into per-channel arrays).
enum class Channel { kR = 0, kG = 1, kB = 2 };

// What one channel's image goes through beyond the green channel's.
struct ChannelOptics {
  double axialPx = 0;  // d_c: the channel's signed defocus radius is s * r_px + d_c (s: the frame's defocus_sign)
  double lateral = 0;  // m_c: the channel's image point is p0 + (1 + m_c) (p - p0), p0 the principal point
  double gain = 1;     // white balance: the linear signal, noise included, times this gain
};

class ColourSimEffect : public SimEffect {
 public:
  // Adds this effect's part to channel c's optics.
  virtual void channel(const SimParams& params, Channel c, ChannelOptics& optics) const = 0;
};

}  // namespace blurmatch::hwsim

// An effect's gain over the frame as the side that implements the effect
// computes it, for the readers of outside input below that side (session/: a
// camera model file) that must judge a gain field without naming the effect or
// writing its formula again. The model's effect registry registers each
// effect's gain hook here as it registers the effect
// (estimation/model/effect_registry.cpp); a program that links no model has none,
// and its readers then check no gain field.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace blurmatch::vocab {

// The frame a gain is computed over: its size and the camera's principal point.
struct GainFrame {
  int width = 0, height = 0;
  double cx = 0, cy = 0;
};

// The gain of an effect with parameter values `values` (the vocabulary's order)
// at the point (x, y) of the frame.
using EffectGain = std::function<double(const std::vector<double>& values, const GainFrame& frame, double x, double y)>;

// Registers `effect`'s gain (replacing one registered before).
void setEffectGain(const std::string& effect, EffectGain gain);
// The gain registered for `effect`, or an empty function.
EffectGain effectGain(const std::string& effect);

}  // namespace blurmatch::vocab

// Frames from a trajectory: the marker's pose as a function of time (linear or
// circular motion), a frame period and an exposure per frame. Each frame is
// rendered at its mid-exposure pose; its motion blur is the marker centre's
// image displacement over the (effective) exposure: l = half its length, theta
// its direction. Defocus is given (defocus_r_px) or follows a thin lens at the
// centre's depth.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "config/status.h"
#include "hw_sim/key_tree.h"
#include "hw_sim/scene.h"

namespace blurmatch::hwsim {

struct ThinLens {
  double focalLengthMm = 16, fNumber = 2.8, focusDistanceM = 1.0, pixelPitchUm = 5.0;
  // Blur-circle radius in pixels for a point at depth `depthM` (seed Eq. 1).
  double radiusPx(double depthM) const;
};

// Appends the trajectory's frames to scene.frames (validating each).
// Errors name "trajectory.<key>" or "trajectory frame N".
Status expandTrajectory(const KeyTree& tree, const nlohmann::json& traj, const EffectSet& sceneEffects,
                        int64_t startNs, double framePeriodUs, Scene& scene);

}  // namespace blurmatch::hwsim

// One trigger output shared by the cameras of a multi-camera rig
// item 7): each camera's capture gets a view of it, a TriggerBackend of its own
// that sees every edge fired. The shared output starts pulsing when the last
// view is started (every camera is then listening, so none misses the first
// edges) and stops when the first view is stopped (a camera that reached its
// frame count or duration), so that every camera is given the same edges.
// Each view's edgesFired() counts the edges it was given.
#pragma once

#include <memory>
#include <vector>

#include "acquisition/trigger.h"

namespace blurmatch::acquisition {

// `strobeView`: the one view given the strobe pulses (the camera whose
// ExposureActive the strobe line reads); -1: every view.
std::vector<std::unique_ptr<TriggerBackend>> shareTrigger(std::unique_ptr<TriggerBackend> trigger, int views,
                                                          int strobeView = -1);

}  // namespace blurmatch::acquisition

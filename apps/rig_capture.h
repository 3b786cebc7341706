// `blurmatch capture` on a rig of several cameras (`cameras:` in the rig file):
// every camera opened and configured, one trigger shared by
// all (the simulated wire goes to every simulated camera, as one GPIO line fans
// out), a session per camera under --out and rig.json beside them tying their
// frames by trigger index (session/rig_index.h).
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "apps/capture_job.h"
#include "session/rig_index.h"

namespace blurmatch::app {

struct RigCaptureHooks {
  std::function<bool()> stopRequested;
  std::function<void(const std::string&)> onWarning;
  // Called for each camera once its capture is prepared, before any frame (in
  // the rig's order, on the caller's thread): `run` sets up the camera's live
  // view here (job.options.onFrameWritten). An error stops the rig capture
  // before anything is recorded.
  std::function<Status(size_t camera, const session::RigCamera&, CaptureJob&)> onPrepared;
  // Every camera's progress (in the rig's order), each time one of them
  // reports (about 4 times a second each), from that camera's thread, under a
  // lock: it must return at once.
  std::function<void(const std::vector<acquisition::CaptureProgress>&)> onProgress;
  // Called once every camera's capture has ended, before the summaries are
  // printed (to end a live progress line).
  std::function<void()> onCapturesEnded;
};

// A verb run on a rig folder (`estimate RIG`, `diagnose RIG`): `run` once per
// camera with its session folder, after a "camera NAME:" line; the first
// failing camera's exit code is returned (the others still run). A rig.json
// that cannot be read is reported as the verb's error.
int forEachRigCamera(std::string_view verb, const std::string& path,
                     const std::function<int(const session::RigCamera&, const std::string& sessionDir)>& run);

// Returns the exit code: 0 every trigger answered by an ok frame in every
// camera, 3 completed with losses, 1 a camera or the disk failed, 2 bad input.
int runRigCapture(std::string_view verb, const CaptureRequestArgs& args, const RigConfig& rig,
                  const RigCaptureHooks& hooks, std::ostream& out);

}  // namespace blurmatch::app

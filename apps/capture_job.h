// A capture as the command line sets it up (`blurmatch capture`, `blurmatch run`):
// the rig file read and validated, the camera opened and configured, the trigger
// made, the session folder created; then run, with the stream statistics saved
// and a summary printed.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>

#include "acquisition/camera.h"
#include "acquisition/capture.h"
#include "acquisition/trigger.h"
#include "config/config.h"
#include "config/status.h"
#include "session/session.h"

namespace blurmatch::app {

struct CaptureRequestArgs {
  std::string rigPath;   // empty: free run with the camera's own settings
  std::string deviceId;  // overrides the rig file's camera.device_id
  std::string outDir;    // the session folder to create
  int64_t frames = 0;    // stop after this many lines (0: no limit)
  double durationS = 0;  // stop after this long (0: no limit)
  bool reconnect = false;
  bool overwrite = false;
  // A multi-camera rig (rig_capture.h): the rig already read, the camera of its
  // `cameras:` list to capture, and no trigger made here (the rig's is shared).
  std::optional<RigConfig> preloadedRig;
  int cameraIndex = -1;
  bool makeTrigger = true;
  // The frames are estimated as they come (`run`): a colour camera (Bayer,
  // RGB8) is refused with session::kColourRefusal once its format is read
  // back, before anything is written: no mosaic is estimated as if it were grey.
  bool refuseColour = false;
};

struct CaptureJob {
  std::optional<RigConfig> rig;
  std::unique_ptr<acquisition::CameraBackend> camera;
  std::unique_ptr<acquisition::TriggerBackend> trigger;  // null: free run or untriggered
  std::unique_ptr<session::SessionWriter> writer;
  acquisition::CaptureOptions options;  // limits, trigger rate, reopen; the caller adds stop and callbacks
};

// Reads and validates a rig file; its messages and warnings go to stderr.
Expected<RigConfig> loadRigForCapture(const std::string& path);

// Everything up to the first frame. What the camera adjusted and the rig
// file's warnings go to stderr. Errors name the file, the field or the camera.
Expected<CaptureJob> prepareCapture(const CaptureRequestArgs& args);

// Runs the capture, saves its stream statistics into session.json, closes the
// session and prints "<dir>: N frames (...)" on `out`. Returns the exit code:
// 0, or 1 when the camera was lost or the disk refused a frame (the session is
// valid up to its last line either way).
int runCaptureJob(std::string_view verb, CaptureJob& job, std::ostream& out);

}  // namespace blurmatch::app

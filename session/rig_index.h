// The rig index: the folder a multi-camera capture writes.
// One session folder per camera, and rig.json beside them tying their frames
// by trigger index:
//
//   RIG/rig.json              {"format": "blurmatch.rig/1", "cameras": [...], "triggers": [...]}
//   RIG/<camera name>/        an ordinary session (session-format.md)
//
// rig.json: `cameras`, each {"name", "device_id", "session"} (the folder,
// relative to RIG and inside it); `trigger` (backend, rate_hz); `triggers`,
// one {"index": k, "frames": [i0, i1, ...]} per trigger fired, with the index
// of the frame in each camera's session that answered it (null: none did);
// `incomplete` while the capture runs. docs/session-format.md, "Rig index".
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace blurmatch::session {

inline constexpr const char* kRigIndexFile = "rig.json";
inline constexpr const char* kRigIndexFormat = "blurmatch.rig/1";

struct RigCamera {
  std::string name;      // the session folder's name
  std::string deviceId;
  std::string session;   // relative to the rig folder
};

struct RigTrigger {
  int64_t index = 0;
  std::vector<std::optional<int64_t>> frames;  // per camera: the frame index, or none
};

struct RigIndex {
  std::vector<RigCamera> cameras;
  nlohmann::json trigger = nlohmann::json::object();
  std::vector<RigTrigger> triggers;
  std::optional<std::string> incomplete;
};

// A folder name for a camera (its device ID with anything but letters, digits,
// '.', '-' and '_' replaced by '_').
std::string rigCameraFolderName(const std::string& deviceId);

// One camera's output of a verb run on a rig folder: FILE.<camera>.EXT for a
// file ("est.json" -> "est.<camera>.json"), DIR/<camera> for a folder (a
// path without an extension); "" stays "".
std::string rigOutputPath(const std::string& path, const std::string& camera);

// True when `path` is a rig folder (holds rig.json) or rig.json itself.
bool isRigIndex(const std::filesystem::path& path);
// The rig folder of `path` (the folder, or rig.json's folder).
std::filesystem::path rigFolder(const std::filesystem::path& path);

// Writes RIG/rig.json atomically.
Status writeRigIndex(const std::filesystem::path& rigDir, const RigIndex& index);
// Reads RIG/rig.json strictly (bounded, no duplicate keys); every camera's
// session folder must resolve inside RIG. Errors name the file and field.
Expected<RigIndex> readRigIndex(const std::filesystem::path& rigDir);

// The triggers table from the cameras' sessions: each frame line's
// trigger_index (a `missing` line included: its trigger got no frame).
Expected<std::vector<RigTrigger>> tieFramesByTrigger(const std::filesystem::path& rigDir,
                                                     const std::vector<RigCamera>& cameras);

// What `blurmatch info` says of a rig: every trigger answered by an ok frame
// in every camera, or why not; the spread of the cameras' start of exposure.
struct RigCheck {
  int64_t triggers = 0;
  int64_t matchedInAll = 0;
  std::vector<int64_t> okPerCamera;       // ok frames answering a trigger
  std::vector<int64_t> missingPerCamera;  // triggers without an ok frame
  std::vector<std::string> problems;      // one line per trigger not matched everywhere (first 20)
  int64_t spreadFrames = 0;               // triggers with a timestamp in every camera
  double spreadMedianUs = 0, spreadMaxUs = 0;  // max - min start of exposure across cameras
};
Expected<RigCheck> checkRigIndex(const std::filesystem::path& rigDir, const RigIndex& index);

}  // namespace blurmatch::session

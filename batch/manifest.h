// The batch manifest (YAML, docs/batch.md): the items of a batch and their steps.
//
//   steps: [estimate, diagnose]          # every item's steps (scene items simulate first)
//   estimate: {psf: exact, directions: 64, jobs: 1}
//   diagnose: {effects: "+response_curve", motion: frame, candidates: on, candidate_frames: 12, report: off}
//   composite: {object: twin, samples: 4}
//   simulate: {noise: on, jobs: 1}
//   plugins: [effects/my_effect.so]       # every verb of every item loads these (--plugin)
//   models: {rig2: models/rig2.yaml}     # a camera model per rig
//   sessions:
//     - path: /data/rig2/2026-12-*       # session folders, rig folders (their cameras), globs of either
//       rig: rig2                        # default: a rig folder's name, else the session's parent folder's
//       steps: [estimate]                # default: the top-level steps
//   scenes:
//     - scene: default                   # or a scene file
//       name: sweep                      # the items' ids are NAME-000, NAME-001, ...
//       rig: sim                         # default "sim"; camera: default NAME
//       set: {noise.read_noise_e: 3}     # scene keys set in every item
//       grid: {"frames[*].r_px": [0.5, 1, 2]}   # one item per combination
//
// Relative paths are relative to the manifest's folder. Every problem is
// reported with the manifest's name and line, all at once.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "batch/item.h"
#include "config/status.h"

namespace blurmatch::batch {

struct ManifestContext {
  std::string name;                 // the manifest's path, as named in errors
  std::filesystem::path baseDir;    // where relative paths start
  std::string defaultSceneYaml;     // the built-in scene, `scene: default`
  std::vector<std::string> plugins; // `blurmatch batch --plugin`: every item's, after the manifest's
};

// Parses and resolves a manifest: globs expanded, rig folders expanded to their
// cameras, grids to their points, every item's id, steps and options. Errors
// (InvalidArgument) name the manifest, line and key; a path that matches
// nothing, a folder that is no session, two items with one id are errors too.
Expected<Plan> parseManifest(std::string_view text, const ManifestContext& context);

// A scene's YAML with `path` set to `value` (YAML text of a scalar or a flow
// list): "noise.read_noise_e", "effects.response_curve.gamma" (mappings made
// where missing), "frames[2].r_px", "frames[*].r_px" (every frame). Errors name
// the path.
Expected<std::string> setSceneKey(std::string_view sceneYaml, std::string_view path, std::string_view valueYaml);

// A name for a file or folder: letters, digits, '.', '-', '_' kept, anything else '_'.
std::string sanitizeId(std::string_view text);

}  // namespace blurmatch::batch

// The batch manifest (`blurmatch batch MANIFEST`, batch/manifest.h): read as the
// verb reads it (readFile within the YAML limit, parseManifest from the
// manifest's folder, then hw_sim's scene reader on every scene item), in a
// folder that holds what a manifest names: a session ("s1"), a second one
// ("day-2"), a rig folder with one camera ("rig", its session "cam0"), a scene
// file ("tiny.yaml") and a camera model file ("model.yaml"), so that the input
// reaches the globs, the rig expansion, the set: and grid: keys and the scenes
// they make.
#include <opencv2/core.hpp>

#include "batch/manifest.h"
#include "config/files.h"
#include "config/limits.h"
#include "fuzz/fuzz_support.h"
#include "hw_sim/scene.h"

namespace {

constexpr const char* kInfo =
    R"({"format": "blurmatch.session/1", "source": "sim:cam-a", "camera": {"width": 8, "height": 6, "bit_depth": 8}})";
constexpr const char* kFrames =
    "{\"index\": 0, \"file\": \"frames/000000.png\", \"trigger_index\": 0, \"timestamp_ns\": 5, \"status\": \"ok\"}\n";
constexpr const char* kRig =
    R"({"format": "blurmatch.rig/1", "trigger": {"backend": "none"},
 "cameras": [{"name": "cam0", "device_id": "sim-0", "session": "cam0"}],
 "triggers": [{"index": 0, "frames": [0]}]})";
constexpr const char* kScene =
    "name: tiny\nseed: 1\ncamera: {width: 64, height: 48}\nframes:\n  - {r_px: 1.0, l_px: 0.5}\n  - {r_px: 2.0}\n";

void writeSession(const std::filesystem::path& dir) {
  using namespace blurmatch;
  std::filesystem::create_directories(dir / "frames");
  fuzz::writeBytes(dir / "session.json", kInfo);
  fuzz::writeBytes(dir / "frames.jsonl", kFrames);
  (void)writePngGray(dir / "frames/000000.png", cv::Mat(6, 8, CV_8UC1, cv::Scalar(90)));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  const auto dir = fuzz::scratch() / "batch";
  static const bool written = [&] {
    writeSession(dir / "s1");
    writeSession(dir / "day-2");
    writeSession(dir / "rig" / "cam0");
    fuzz::writeBytes(dir / "rig" / "rig.json", kRig);
    fuzz::writeBytes(dir / "tiny.yaml", kScene);
    fuzz::writeBytes(dir / "model.yaml", "format: blurmatch.camera_model/1\n");
    return true;
  }();
  (void)written;
  const auto manifest = dir / "manifest.yaml";
  fuzz::writeBytes(manifest, fuzz::asText(data, size));
  auto text = readFile(manifest, limits::kYamlBytes);
  if (!text) return 0;
  batch::ManifestContext context;
  context.name = manifest.string();
  context.baseDir = dir;
  context.defaultSceneYaml = std::string(hwsim::defaultSceneYaml());
  auto plan = batch::parseManifest(*text, context);
  if (!plan) return 0;
  for (const auto& item : plan->items)
    if (item.kind == "scene") (void)hwsim::parseScene(item.sceneYaml, item.source);
  return 0;
}

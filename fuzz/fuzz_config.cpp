// The configuration YAML (rig, camera, model: the first byte picks the kind) and
// its validation.
#include <string>

#include "config/config.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  if (size < 1) return 0;
  const std::string_view text = fuzz::asText(data + 1, size - 1);
  switch (data[0] % 3) {
    case 0:
      if (auto c = loadRigConfigFromString(text, "rig.yaml")) (void)validate(*c);
      break;
    case 1:
      if (auto c = loadCameraConfigFromString(text, "camera.yaml")) (void)validate(*c);
      break;
    default:
      if (auto c = loadModelConfigFromString(text, "model.yaml")) (void)validate(*c);
      break;
  }
  return 0;
}

// hw_sim's scene YAML: parsing and validation of every frame (nothing is rendered).
#include "fuzz/fuzz_support.h"
#include "hw_sim/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)blurmatch::hwsim::parseScene(blurmatch::fuzz::asText(data, size), "scene.yaml");
  return 0;
}

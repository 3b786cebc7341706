// The camera model file (blurmatch.camera_model/1) that estimate, composite and
// run read with --model.
#include <string>

#include "fuzz/fuzz_support.h"
#include "session/camera_model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)blurmatch::session::parseCameraModel(std::string(blurmatch::fuzz::asText(data, size)), "camera.yaml");
  return 0;
}

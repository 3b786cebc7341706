// The diagnosis JSON (`blurmatch diagnose --json`) that composite and run read
// with --model, through the one reader every verb uses
// (session::cameraModelFromDiagnosisJson).
#include <string>

#include "fuzz/fuzz_support.h"
#include "session/camera_model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const blurmatch::session::SessionInfo info = [] {
    blurmatch::session::SessionInfo i;
    i.camera.width = 640;
    i.camera.height = 480;
    i.camera.intrinsics = blurmatch::session::Intrinsics{800, 800, 319.5, 239.5, {-0.1, 0.01, 0, 0, 0}};
    return i;
  }();
  (void)blurmatch::session::cameraModelFromDiagnosisJson(std::string(blurmatch::fuzz::asText(data, size)),
                                                         "diagnosis.json", info);
  return 0;
}

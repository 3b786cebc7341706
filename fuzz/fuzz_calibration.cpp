// The calibration reader (OpenCV YAML, ROS camera_info).
#include "acquisition/calibration.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  const auto path = fuzz::scratch() / "calibration.yaml";
  fuzz::writeBytes(path, fuzz::asText(data, size));
  (void)acquisition::loadIntrinsics(path, 1024, 768);
  return 0;
}

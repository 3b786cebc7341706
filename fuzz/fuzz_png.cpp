// The PNG frame loader: header checks and the full decode.
#include "config/files.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace blurmatch;
  const auto path = fuzz::scratch() / "frame.png";
  fuzz::writeBytes(path, fuzz::asText(data, size));
  (void)readPngInfo(path);
  (void)readPngGray(path);
  return 0;
}

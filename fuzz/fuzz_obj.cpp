// The OBJ reader of composite --object FILE.obj.
#include <string>

#include "fuzz/fuzz_support.h"
#include "render/objects.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)blurmatch::render::parseObj(std::string(blurmatch::fuzz::asText(data, size)), "object.obj");
  return 0;
}

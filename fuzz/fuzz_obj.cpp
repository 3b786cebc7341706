// The OBJ reader of composite --object FILE.obj, and its MTL reader (mtllib:
// the same bytes read as a material library, textures not read).
#include <string>

#include "fuzz/fuzz_support.h"
#include "render/objects.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(blurmatch::fuzz::asText(data, size));
  (void)blurmatch::render::parseObj(text, "object.obj");
  (void)blurmatch::render::parseMtl(text, "object.mtl", nullptr);
  return 0;
}

// Hardware: the rig's camera. Set BLURMATCH_RIG_CAMERA to its device ID (as
// `blurmatch cameras` lists it); exits 77 (skipped) where it is not set.
#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "acquisition/discovery.h"

namespace blurmatch {
namespace {

TEST(RigCamera, IsDiscovered) {
  const std::string wanted = std::getenv("BLURMATCH_RIG_CAMERA");
  auto cameras = acquisition::listCameras();
  ASSERT_TRUE(cameras.hasValue()) << cameras.status().message();
  bool found = false;
  for (const auto& c : *cameras) found = found || c.deviceId == wanted;
  EXPECT_TRUE(found) << "camera " << wanted << " not found among " << cameras->size() << " camera(s)";
}

}  // namespace
}  // namespace blurmatch

int main(int argc, char** argv) {
  const char* camera = std::getenv("BLURMATCH_RIG_CAMERA");
  if (!camera || !*camera) {
    std::printf("SKIPPED: needs a real camera: set BLURMATCH_RIG_CAMERA to its device ID "
                "(see `blurmatch cameras`)\n");
    return 77;
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

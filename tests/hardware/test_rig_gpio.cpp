// Hardware: a GPIO chip for triggers. Exits 77 (skipped) where the kernel has none.
#include <cstdio>
#include <cstdlib>

#include <gtest/gtest.h>

#include "acquisition/discovery.h"

namespace blurmatch {
namespace {

TEST(RigGpio, EveryChipOpensAndHasLines) {
  auto chips = acquisition::listGpioChips();
  ASSERT_TRUE(chips.hasValue()) << chips.status().message();
  ASSERT_FALSE(chips->empty());
  for (const auto& chip : *chips) {
    EXPECT_FALSE(chip.name.empty()) << chip.path;
    EXPECT_GT(chip.lineCount, 0) << chip.path;
  }
}

}  // namespace
}  // namespace blurmatch

int main(int argc, char** argv) {
  auto chips = blurmatch::acquisition::listGpioChips();
  if (!chips.hasValue() || chips->empty()) {
    std::printf("SKIPPED: needs a GPIO chip (/dev/gpiochip*, e.g. a rig's or the gpio-sim kernel module); "
                "this machine has none\n");
    return 77;
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

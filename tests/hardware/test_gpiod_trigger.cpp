// Hardware: the gpiod trigger on a real chip (a rig, or the gpio-sim kernel
// module). Exits 77 (skipped) where the kernel has no GPIO chip.
#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "acquisition/discovery.h"
#include "acquisition/trigger.h"

namespace blurmatch::acquisition {
namespace {

std::string chipPath() { return listGpioChips()->front().path; }

TEST(GpiodTrigger, PulsesAtTheRateWithTimestampedEdges) {
  TriggerOptions o;
  o.backend = "gpiod";
  o.chip = chipPath();
  o.line = std::getenv("BLURMATCH_GPIO_LINE") ? std::atoi(std::getenv("BLURMATCH_GPIO_LINE")) : 0;
  auto t = createTrigger(o);
  ASSERT_TRUE(t.hasValue()) << t.status().message();
  ASSERT_TRUE((*t)->start(100, 1000).isOk());
  while ((*t)->edgesFired() < 20) {
  }
  (*t)->stop();
  auto edges = (*t)->takeEdges();
  ASSERT_GE(edges.size(), 20u);
  for (size_t i = 1; i < edges.size(); ++i) EXPECT_GT(edges[i].timestampNs, edges[i - 1].timestampNs);
}

TEST(GpiodTrigger, BadLineNumberIsInvalid) {
  TriggerOptions o;
  o.backend = "gpiod";
  o.chip = chipPath();
  o.line = 100000;
  auto t = createTrigger(o);
  ASSERT_FALSE(t.hasValue());
  EXPECT_EQ(t.status().code(), StatusCode::kInvalidArgument);
}

TEST(GpiodTrigger, BusyLineIsADeviceError) {
  TriggerOptions o;
  o.backend = "gpiod";
  o.chip = chipPath();
  auto first = createTrigger(o);
  ASSERT_TRUE(first.hasValue()) << first.status().message();
  auto second = createTrigger(o);
  ASSERT_FALSE(second.hasValue());
  EXPECT_EQ(second.status().code(), StatusCode::kDeviceError);
}

}  // namespace
}  // namespace blurmatch::acquisition

int main(int argc, char** argv) {
  auto chips = blurmatch::acquisition::listGpioChips();
  if (!chips.hasValue() || chips->empty()) {
    std::printf("SKIPPED: the gpiod trigger needs a GPIO chip (/dev/gpiochip*: a rig's, or the gpio-sim "
                "kernel module); this machine has none\n");
    return 77;
  }
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

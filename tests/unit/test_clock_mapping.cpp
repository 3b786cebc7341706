// The camera's clock mapped to the host's (acquisition/capture.h,
// fitClockMapping): a known offset, drift and jitter are recovered, and too
// little data gives no mapping.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "acquisition/capture.h"

namespace blurmatch::acquisition {
namespace {

TEST(ClockMapping, RecoversOffsetDriftAndTheJittersSize) {
  std::mt19937 rng(3);
  std::normal_distribution<double> jitterUs(0.0, 40.0);
  const int64_t camera0 = 5'000'000'000, host0 = 1'700'000'000'000'000'000;
  const double drift = 25e-6;  // the camera's clock 25 ppm slow against the host's
  std::vector<std::pair<int64_t, int64_t>> pairs;
  for (int i = 0; i < 3000; ++i) {
    const int64_t camera = camera0 + static_cast<int64_t>(i) * 33'333'333;
    const double host = static_cast<double>(host0) + (1.0 + drift) * static_cast<double>(camera - camera0) +
                        800e3 /* transfer, us */ + jitterUs(rng) * 1e3;
    pairs.emplace_back(camera, static_cast<int64_t>(host));
  }
  const ClockMapping m = fitClockMapping(pairs);
  ASSERT_EQ(m.frames, 3000);
  EXPECT_EQ(m.camera0Ns, camera0);
  EXPECT_NEAR(m.driftPpm(), 25.0, 0.1);
  EXPECT_NEAR(static_cast<double>(m.hostAtCamera0Ns() - host0), 800e3, 5e3);
  EXPECT_NEAR(m.residualRmsUs, 40.0, 2.0);
  EXPECT_GT(m.residualMaxUs, 100.0);
}

TEST(ClockMapping, TooLittleDataGivesNone) {
  EXPECT_EQ(fitClockMapping({}).frames, 0);
  EXPECT_EQ(fitClockMapping({{1, 2}}).frames, 0);
  EXPECT_EQ(fitClockMapping({{5, 2}, {5, 9}}).frames, 0) << "every camera timestamp equal";
}

}  // namespace
}  // namespace blurmatch::acquisition

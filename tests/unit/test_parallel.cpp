// config/parallel.h: the one pool. Every index exactly once, whatever the
// thread count; the caller's callback on the caller's thread, with a count
// that only grows and ends at n.
#include <atomic>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "config/parallel.h"

namespace blurmatch {
namespace {

TEST(ParallelFor, EachIndexOnceOnAnyNumberOfThreads) {
  for (int threads : {1, 2, 3, 8, 64})
    for (size_t n : {size_t(0), size_t(1), size_t(5), size_t(1000)}) {
      std::vector<std::atomic<int>> hits(n);
      parallelFor(n, threads, [&](size_t i) { ++hits[i]; });
      for (size_t i = 0; i < n; ++i) EXPECT_EQ(hits[i].load(), 1) << "n " << n << " threads " << threads << " i " << i;
    }
}

TEST(ParallelFor, TheCallersCallbackRunsOnTheCallerWithAGrowingCount) {
  const auto caller = std::this_thread::get_id();
  std::atomic<int> otherThreads{0};
  size_t last = 0;
  bool growing = true;
  parallelFor(
      200, 4,
      [&](size_t) {
        if (std::this_thread::get_id() != caller) ++otherThreads;
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      },
      [&](size_t finished) {
        EXPECT_EQ(std::this_thread::get_id(), caller);
        growing = growing && finished > last && finished <= 200;
        last = finished;
      });
  EXPECT_TRUE(growing);
  EXPECT_GT(otherThreads.load(), 0) << "the work was shared";
}

}  // namespace
}  // namespace blurmatch

// config/parallel.h: the one pool. Every index exactly once, whatever the
// thread count; the caller's callback on the caller's thread, with a count
// that only grows and ends at n.
#include <atomic>
#include <chrono>
#include <new>
#include <stdexcept>
#include <string>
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

// An exception on a helper thread would end the process (std::terminate); it is
// carried to the caller instead, after every thread has stopped.
TEST(ParallelFor, AnExceptionOnAnyThreadReachesTheCallerAndStopsTheWork) {
  std::atomic<int> ran{0};
  const auto caller = std::this_thread::get_id();
  bool threwOnHelper = false;
  try {
    parallelFor(1000, 4, [&](size_t i) {
      ++ran;
      if (i >= 20 && std::this_thread::get_id() != caller) throw std::runtime_error("helper failed at " + std::to_string(i));
      std::this_thread::sleep_for(std::chrono::microseconds(20));
    });
  } catch (const std::runtime_error& e) {
    threwOnHelper = std::string(e.what()).find("helper failed") == 0;
  }
  EXPECT_TRUE(threwOnHelper);
  EXPECT_LT(ran.load(), 1000) << "no index is started after the failure (but those in flight)";
  EXPECT_THROW(parallelFor(3, 1, [](size_t i) { if (i == 1) throw std::bad_alloc(); }), std::bad_alloc);
}

}  // namespace
}  // namespace blurmatch

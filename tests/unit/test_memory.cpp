// keepFreedMemoryForReuse (config/memory.h): frame-sized buffers allocated and
// freed over and over fault nothing in once the heap holds them. It once went
// silently missing (its glibc test ran before any libc header when the unity
// build grouped the file first), and ArUco's detection in the timing bench took
// 18.8 ms a frame instead of 2.8.
#include <sys/resource.h>

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

#include "config/memory.h"

namespace blurmatch {
namespace {

long minorFaults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

TEST(KeepFreedMemoryForReuse, FrameSizedBuffersFaultNothingInOnceTheHeapHoldsThem) {
#if !defined(__GLIBC__)
  GTEST_SKIP() << "not glibc: keepFreedMemoryForReuse is a no-op";
#endif
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "under AddressSanitizer, whose allocator is not glibc's";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "under AddressSanitizer, whose allocator is not glibc's";
#endif
#endif
  keepFreedMemoryForReuse();
  // A frame's worth of OpenCV buffers: 1024x768 8-bit and 16-bit, and larger scratch.
  const size_t sizes[] = {3u << 20, 786432, 2u << 20, 6u << 20, 786432 * 2};
  volatile unsigned sink = 0;
  long before = 0;
  for (int round = 0; round < 6; ++round) {
    if (round == 1) before = minorFaults();  // the first round grows the heap
    void* blocks[5];
    for (int k = 0; k < 5; ++k) {
      blocks[k] = std::malloc(sizes[k]);
      ASSERT_NE(blocks[k], nullptr);
      std::memset(blocks[k], round + 1, sizes[k]);
      sink = sink + static_cast<unsigned char*>(blocks[k])[sizes[k] - 1];
    }
    for (int k = 4; k >= 0; --k) std::free(blocks[k]);
  }
  // Without it glibc unmaps or trims them and every round faults ~3,400 pages in.
  EXPECT_LT(minorFaults() - before, 200) << "sink " << sink;
}

}  // namespace
}  // namespace blurmatch

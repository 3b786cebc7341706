#include "config/memory.h"

// <cstddef> first: it brings <features.h>, which defines __GLIBC__. Without a
// libc header before the test, __GLIBC__ was defined only when the unity build
// put another file ahead of this one, and mallopt silently went missing when
// the grouping changed (ArUco's detection in the timing bench 2.8 -> 18.8 ms).
#include <cstddef>

#if defined(__GLIBC__)
#include <malloc.h>
#else
#warning "keepFreedMemoryForReuse is a no-op without glibc"
#endif

namespace blurmatch {

void keepFreedMemoryForReuse() {
#if defined(__GLIBC__)
  // Setting either turns off glibc's own adjustment of both thresholds.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest (HEAP_MAX / 2 on 64-bit)
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

}  // namespace blurmatch

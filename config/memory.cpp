#include "config/memory.h"

#if defined(__GLIBC__)
#include <malloc.h>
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

// How the process's heap treats freed memory.
#pragma once

namespace blurmatch {

// Keeps freed heap memory in the process for the next allocation instead of
// handing it back to the kernel. Frame-sized buffers (hundreds of KB to a few
// MB, allocated and freed at every frame by OpenCV and by us) otherwise make
// glibc's malloc unmap or trim them each time, and the next frame faults every
// page in again: on a 1024x768 frame that was five sixths of OpenCV ArUco's
// detection time and a twelfth of our estimate's (docs/benchmarks.md). With
// blocks below 32 MiB taken from the heap and freed memory kept up to 256 MiB
// at its top, the steady state faults nothing in; the process keeps its peak.
// Call once, at the start of main, before any thread starts. A no-op without glibc.
void keepFreedMemoryForReuse();

}  // namespace blurmatch

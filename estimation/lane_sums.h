// Sums over pixels in kLanes partial sums: the loops of the normal equations
// (the joint fit's, the paper fits', the side fits') add each pixel's terms to
// the partial sums of lane i % kLanes, each lane's in pixel order, and add the
// lanes up at the end. GCC vectorises that across the lanes; one running sum
// of doubles per term it will not (the additions may not be reordered). The
// results differ from one running sum's only in the order of the additions.
#pragma once

#include <cstddef>

namespace blurmatch::estimation {

inline constexpr int kSumLanes = 8;

// add(i, lane) for i = 0 .. n-1: pixels kSumLanes at a time in lanes
// 0 .. kSumLanes-1, the rest in lanes 0 ... `add` must be inlined for the
// loop to vectorise (a lambda with __attribute__((always_inline))).
template <typename Add>
__attribute__((always_inline)) inline void forEachInLanes(std::size_t n, Add&& add) {
  std::size_t i0 = 0;
  for (; i0 + kSumLanes <= n; i0 += kSumLanes)
    for (int lane = 0; lane < kSumLanes; ++lane) add(i0 + lane, lane);
  for (int lane = 0; i0 + lane < n; ++lane) add(i0 + lane, lane);
}

// sum[t] = the lanes of acc[t] added up, for t in [from, to).
template <int kTerms>
inline void addUpLanes(const double (&acc)[kTerms][kSumLanes], double (&sum)[kTerms], int from = 0,
                       int to = kTerms) {
  for (int t = from; t < to; ++t) {
    sum[t] = 0;
    for (int lane = 0; lane < kSumLanes; ++lane) sum[t] += acc[t][lane];
  }
}

}  // namespace blurmatch::estimation

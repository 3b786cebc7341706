// The Bayer colour filter array's layout: which channel a pattern puts at a
// pixel. The one definition the estimator (estimation/colour/) and hw_sim
// (hw_sim/colour, its mosaic) both read; BayerPattern itself is config.h's.
#pragma once

#include "config/config.h"

namespace blurmatch {

// The channel (0 R, 1 G, 2 B) of pixel (x, y) under `pattern` (the pattern
// names the top-left 2 x 2 block row by row: BayerRG is R G / G B); -1 for kNone.
constexpr int bayerChannelAt(BayerPattern pattern, int x, int y) {
  // Each pattern's 2 x 2 block, row by row: [y & 1][x & 1].
  constexpr int kRG[2][2] = {{0, 1}, {1, 2}}, kGR[2][2] = {{1, 0}, {2, 1}};
  constexpr int kGB[2][2] = {{1, 2}, {0, 1}}, kBG[2][2] = {{2, 1}, {1, 0}};
  const int r = y & 1, c = x & 1;
  switch (pattern) {
    case BayerPattern::kRG: return kRG[r][c];
    case BayerPattern::kGR: return kGR[r][c];
    case BayerPattern::kGB: return kGB[r][c];
    case BayerPattern::kBG: return kBG[r][c];
    case BayerPattern::kNone: break;
  }
  return -1;
}

}  // namespace blurmatch

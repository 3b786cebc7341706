#include "hw_sim/marker_painter.h"

#include <algorithm>
#include <cmath>

namespace blurmatch::hwsim {

MarkerPainter::MarkerPainter(const MarkerLook& look)
    : ink_(look.inkAlbedo),
      paper_(look.paperAlbedo),
      background_(look.backgroundAlbedo),
      quietEdge_(look.backgroundAlbedo != look.paperAlbedo) {
  const auto slots = marker::slotsForId(look.id);
  for (int k = 0; k < marker::kSlotCount; ++k)
    if (slots[static_cast<size_t>(k)]) dots_.push_back(marker::slotCentre(k));
}

double MarkerPainter::edgeDistance(double x, double y) const {
  const double m = std::max(std::abs(x), std::abs(y));  // max-norm: never above the true distance
  double d = std::abs(m - marker::kBodyHalfSide);
  if (quietEdge_) d = std::min(d, std::abs(m - marker::kQuietHalfSide));
  const double r = std::hypot(x, y);
  d = std::min(d, std::abs(r - marker::kDiskRadius));
  const double annulus = std::abs(r - marker::kSlotCircleRadius) - marker::kDotRadius;
  if (annulus < d) {
    for (const auto& c : dots_) d = std::min(d, std::abs(std::hypot(x - c.x, y - c.y) - marker::kDotRadius));
  }
  return d;
}

}  // namespace blurmatch::hwsim

#include "marker/marker_spec.h"

#include <array>
#include <cmath>
#include <numbers>

namespace blurmatch::marker {

double slotAngleRad(int k) { return (kSlotFirstAngleDeg + kSlotStepDeg * k) * std::numbers::pi / 180.0; }

Point2 slotCentre(int k) {
  // Computed once (paintAt asks for every dot at every point it paints).
  static const std::array<Point2, kSlotCount> kCentres = [] {
    std::array<Point2, kSlotCount> c{};
    for (int i = 0; i < kSlotCount; ++i) {
      const double a = slotAngleRad(i);
      c[static_cast<size_t>(i)] = {kSlotCircleRadius * std::cos(a), kSlotCircleRadius * std::sin(a)};
    }
    return c;
  }();
  return kCentres.at(static_cast<size_t>(k));
}

std::array<bool, kSlotCount> slotsForId(int id) {
  std::array<bool, kSlotCount> slots{};
  slots[kOrientationSlot] = true;
  for (size_t bit = 0; bit < kBitSlots.size(); ++bit) slots[static_cast<size_t>(kBitSlots[bit])] = (id >> bit) & 1;
  return slots;
}

bool isInsideQuietZone(double x, double y) { return std::abs(x) <= kQuietHalfSide && std::abs(y) <= kQuietHalfSide; }

Paint paintAt(int id, double x, double y) {
  if (std::abs(x) > kBodyHalfSide || std::abs(y) > kBodyHalfSide) return Paint::kWhite;
  if (x * x + y * y <= kDiskRadius * kDiskRadius) return Paint::kWhite;
  const auto slots = slotsForId(id);
  for (int k = 0; k < kSlotCount; ++k) {
    if (!slots[static_cast<size_t>(k)]) continue;
    Point2 c = slotCentre(k);
    double dx = x - c.x, dy = y - c.y;
    if (dx * dx + dy * dy <= kDotRadius * kDotRadius) return Paint::kWhite;
  }
  return Paint::kBlack;
}

std::array<Point2, 4> cornersUnit() {
  return {Point2{-0.5, 0.5}, Point2{0.5, 0.5}, Point2{0.5, -0.5}, Point2{-0.5, -0.5}};
}

std::optional<Decoded> decodeSlots(const std::array<bool, kSlotCount>& observed) {
  std::optional<Decoded> found;
  for (int q = 0; q < 4; ++q) {
    // Canonical slot c is observed at slot (c + 3q) mod 12.
    auto at = [&](int c) { return observed[static_cast<size_t>((c + 3 * q) % kSlotCount)]; };
    if (!at(0) || at(3) || at(6) || at(9)) continue;
    if (found) return std::nullopt;  // cannot happen with a valid marker; be strict
    Decoded d;
    d.quarterTurns = q;
    for (size_t bit = 0; bit < kBitSlots.size(); ++bit)
      if (at(kBitSlots[bit])) d.id |= 1 << bit;
    found = d;
  }
  return found;
}

}  // namespace blurmatch::marker

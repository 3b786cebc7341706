// The blurmatch marker, version 1, exactly as docs/marker.md defines it.
//
// All lengths in units of the marker side s (the side of the black body).
// Marker coordinates: origin at the body's centre, x right, y towards the top
// edge of the printed marker, z out of the paper; the marker lies in z = 0.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

namespace blurmatch::marker {

inline constexpr double kQuietHalfSide = 0.75;   // white square, half side (1.5 s wide)
inline constexpr double kBodyHalfSide = 0.5;     // black square |x|, |y| <= 0.5
inline constexpr double kDiskRadius = 0.22;      // white disk at the centre: the circular edge
inline constexpr double kDotRadius = 0.035;      // white ID dots
inline constexpr double kSlotCircleRadius = 0.38;
inline constexpr int kSlotCount = 12;
inline constexpr double kSlotFirstAngleDeg = 15.0;  // slot k at 15 + 30 k degrees, CCW from +x
inline constexpr double kSlotStepDeg = 30.0;

// Slots {0, 3, 6, 9} carry orientation: slot 0 is always white, 3, 6, 9 never.
inline constexpr int kOrientationSlot = 0;
// Slots of the ID bits, least significant first.
inline constexpr std::array<int, 8> kBitSlots = {1, 2, 4, 5, 7, 8, 10, 11};
inline constexpr int kMaxId = 255;

// The clearances of marker.md, in units of s.
inline constexpr double kClearanceCircleToDot = 0.125;
inline constexpr double kClearanceDotToSide = 0.098;
inline constexpr double kDotHalfAngleDeg = 5.3;

struct Point2 {
  double x = 0, y = 0;
};

// Centre of slot k (0..11) in marker units.
Point2 slotCentre(int k);
// Angle of slot k in radians, CCW from +x.
double slotAngleRad(int k);

// Which of the 12 slots hold a white dot for `id` (0..255): slot 0 and the set bits.
std::array<bool, kSlotCount> slotsForId(int id);

enum class Paint { kWhite, kBlack };

// The marker's colour at (x, y) in marker units, painted in the order of the spec:
// quiet zone white, body black, disk white, dots white. Outside the quiet zone
// the answer is kWhite too (the paper); callers that model a background beyond
// the paper test isInsideQuietZone() first.
Paint paintAt(int id, double x, double y);
bool isInsideQuietZone(double x, double y);

// The corners for the pose (OpenCV SOLVEPNP_IPPE_SQUARE order), in marker units:
// 0 (-0.5, +0.5) top-left, 1 (+0.5, +0.5) top-right, 2 (+0.5, -0.5) bottom-right,
// 3 (-0.5, -0.5) bottom-left. Multiply by s for metres.
std::array<Point2, 4> cornersUnit();

struct Decoded {
  int id = 0;
  // How many quarter turns (CCW, in marker coordinates) the observed slot
  // pattern is rotated from the canonical one: observed slot k holds canonical
  // slot (k - 3 * quarterTurns) mod 12.
  int quarterTurns = 0;
};

// Decodes the 12 observed slot values (true = white dot), observed slot k being
// the one at 15 + 30 k degrees in the observer's frame. Returns nothing if no
// rotation has exactly one white orientation slot at position 0.
std::optional<Decoded> decodeSlots(const std::array<bool, kSlotCount>& observed);

}  // namespace blurmatch::marker

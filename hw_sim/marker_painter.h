// The marker's albedo at a point of its plane, fast, exactly as marker::paintAt
// paints it (a unit test checks the two agree), with the background beyond the
// quiet zone, and a lower bound of the distance to the nearest colour boundary.
#pragma once

#include <vector>

#include "marker/marker_spec.h"

namespace blurmatch::hwsim {

struct MarkerLook {
  int id = 0;
  double sizeM = 0.1;             // side of the black body
  double inkAlbedo = 0.05;
  double paperAlbedo = 0.85;
  double backgroundAlbedo = 0.3;  // the plane beyond the quiet zone
};

class MarkerPainter {
 public:
  explicit MarkerPainter(const MarkerLook& look);

  // Albedo at (x, y) in marker units (units of the body side s).
  double albedo(double x, double y) const {
    const double ax = x < 0 ? -x : x, ay = y < 0 ? -y : y;
    const double m = ax > ay ? ax : ay;
    if (m > marker::kQuietHalfSide) return background_;
    if (m > marker::kBodyHalfSide) return paper_;
    const double r2 = x * x + y * y;
    if (r2 <= kDisk2) return paper_;
    if (r2 >= kAnnulusLo2 && r2 <= kAnnulusHi2) {
      for (const auto& c : dots_) {
        const double dx = x - c.x, dy = y - c.y;
        if (dx * dx + dy * dy <= kDot2) return paper_;
      }
    }
    return ink_;
  }

  // A lower bound of the distance (marker units) from (x, y) to the nearest
  // boundary between two different albedos.
  double edgeDistance(double x, double y) const;

  double background() const { return background_; }

 private:
  static constexpr double kDisk2 = marker::kDiskRadius * marker::kDiskRadius;
  static constexpr double kDot2 = marker::kDotRadius * marker::kDotRadius;
  static constexpr double kAnnulusLo2 =
      (marker::kSlotCircleRadius - marker::kDotRadius) * (marker::kSlotCircleRadius - marker::kDotRadius);
  static constexpr double kAnnulusHi2 =
      (marker::kSlotCircleRadius + marker::kDotRadius) * (marker::kSlotCircleRadius + marker::kDotRadius);
  double ink_, paper_, background_;
  bool quietEdge_;  // the quiet zone's border is an edge (background differs from paper)
  std::vector<marker::Point2> dots_;
};

}  // namespace blurmatch::hwsim

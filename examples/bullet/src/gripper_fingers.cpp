#include "cider_bullet/gripper_fingers.hpp"

#include "cider_bullet/fixture_parts.hpp"

#include <limits>

namespace cider_bullet {

Boxes gripper_fingers(const Boxes& held) {
  const double half_width = 8 * mm, half_thickness = 4 * mm, grip = 2 * mm, reach = 40 * mm;
  double side = 0, top = -std::numeric_limits<double>::infinity();
  for (const Box& b : held) {
    const Vec3 r = b.pose.linear().cwiseAbs() * b.half;
    side = std::max(side, std::abs(b.pose.translation().y()) + r.y());
    top = std::max(top, b.pose.translation().z() + r.z());
  }
  const Vec3 half(half_width, half_thickness, 0.5 * (grip + reach));
  const double z = top - grip + half.z(), y = side + half_thickness;
  return {box(half, Vec3(0, -y, z)), box(half, Vec3(0, y, z))};
}

}  // namespace cider_bullet

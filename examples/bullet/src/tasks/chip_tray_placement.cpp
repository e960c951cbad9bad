#include "cider_bullet/tasks/chip_tray_placement.hpp"

#include "cider_bullet/fixture_parts.hpp"

#include <cmath>

namespace cider_bullet {

TaskSpec chip_tray_placement(const Fit& fit) {
  TaskSpec t;
  t.name = "chip_tray_placement";
  const double tx = 157.5 * mm, ty = 68 * mm, tz = 6 * mm, depth = 10 * mm;
  t.held = {box(Vec3(tx, ty, tz), Vec3::Zero())};
  t.fixture = perforated_plate(200 * mm, 110 * mm, 0.0, depth, {{0, 0, 158.5 * mm + fit.extra_clearance, 69 * mm + fit.extra_clearance}});
  t.fixture_nominal = make_pose(Vec3(0.02, 0.13, 0.0));
  t.fixture_jitter = Vec3(0.015, 0.015, 0.0);
  t.fixture_yaw_jitter = 0.15;
  t.goal_in_fixture = make_pose(Vec3(0, 0, tz));
  t.entry = depth;
  t.clearance = 1 * mm;
  t.lever = std::hypot(tx, ty);
  t.feature = Vec3(0, 0, -tz);
  t.success = SuccessRegion{-0.003, 0.0005, 0.002, 0.01};
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

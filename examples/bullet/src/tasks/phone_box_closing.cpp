#include "cider_bullet/tasks/phone_box_closing.hpp"

#include "cider_bullet/fixture_parts.hpp"

#include <cmath>

namespace cider_bullet {

TaskSpec phone_box_closing(const Fit& fit) {
  TaskSpec t;
  t.name = "phone_box_closing";
  const double lx = 89 * mm, ly = 44 * mm, wall = 0.7 * mm, skirt = 25 * mm, top = 3 * mm;
  t.held = {box(Vec3(lx, ly, 0.5 * top), Vec3(0, 0, 0.5 * top)),
            box(Vec3(lx, 0.5 * wall, 0.5 * skirt), Vec3(0, ly - 0.5 * wall, -0.5 * skirt)),
            box(Vec3(lx, 0.5 * wall, 0.5 * skirt), Vec3(0, -ly + 0.5 * wall, -0.5 * skirt)),
            box(Vec3(0.5 * wall, ly - wall, 0.5 * skirt), Vec3(lx - 0.5 * wall, 0, -0.5 * skirt)),
            box(Vec3(0.5 * wall, ly - wall, 0.5 * skirt), Vec3(-lx + 0.5 * wall, 0, -0.5 * skirt))};
  const double tight_by = 43 * mm, bx = 87.5 * mm - fit.extra_clearance, by = tight_by - fit.extra_clearance, bh = 40 * mm;
  t.fixture = {box(Vec3(bx, by, 0.5 * bh), Vec3(0, 0, 0.5 * bh))};
  t.fixture_nominal = make_pose(Vec3(-0.04, 0.10, 0.0));
  t.fixture_jitter = Vec3(0.015, 0.015, 0.0);
  t.fixture_yaw_jitter = 0.2;
  t.goal_in_fixture = make_pose(Vec3(0, 0, bh));
  t.entry = skirt;
  t.clearance = (ly - wall) - tight_by;
  t.lever = std::hypot(lx, ly);
  t.feature = Vec3(0, 0, -skirt);
  t.success = SuccessRegion{-0.003, 0.0005, 0.001, 0.01};
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

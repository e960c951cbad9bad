#include "cider_bullet/tasks/safety_hook_coupling.hpp"

#include "cider_bullet/fixture_parts.hpp"

#include <cmath>

namespace cider_bullet {

TaskSpec safety_hook_coupling(const Fit& fit) {
  TaskSpec t;
  t.name = "safety_hook_coupling";
  const double body = 7.5 * mm, pin_half = 2 * mm, pin_len = 12 * mm, hole_half = pin_half + 0.3 * mm + fit.extra_clearance;
  const std::vector<Eigen::Vector2d> pins_yz{{0, 12 * mm}, {12 * mm, -8 * mm}, {-12 * mm, -8 * mm}};
  t.held = {box(Vec3(body, 20 * mm, 20 * mm), Vec3::Zero())};
  std::vector<Hole> holes;
  for (const auto& p : pins_yz) {
    t.held.push_back(box(Vec3(0.5 * pin_len, pin_half, pin_half), Vec3(body + 0.5 * pin_len, p.x(), p.y())));
    holes.push_back({p.y(), p.x(), hole_half, hole_half});  // canonical x = fixture z, y = y
  }
  t.fixture = transformed(blind_block(25 * mm, 25 * mm, pin_len + 2 * mm, 10 * mm, holes),
                          make_pose(Vec3::Zero(), normal_to_minus_x()));
  t.fixture_nominal = make_pose(Vec3(0.16, 0.08, 0.12), 0.0, 15.0 * std::acos(-1.0) / 180.0, 0.0);
  t.fixture_jitter = Vec3(0.01, 0.015, 0.01);
  t.fixture_yaw_jitter = 0.15;
  t.goal_in_fixture = make_pose(Vec3(-body, 0, 0));
  t.axis_in_fixture = Vec3::UnitX();
  t.entry = pin_len;
  t.clearance = 0.3 * mm;
  t.lever = std::hypot(body + pin_len, 14.5 * mm);
  t.feature = Vec3(body + pin_len, 0, 0);
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

#include "cider_bullet/tasks/socket_insertion.hpp"

#include "cider_bullet/fixture_parts.hpp"

#include <cmath>

namespace cider_bullet {

TaskSpec socket_insertion(const Fit& fit) {
  TaskSpec t;
  t.name = "socket_insertion";
  const double prong_half = 2 * mm, prong_len = 16 * mm, pitch = 9.5 * mm, body_hz = 12.5 * mm;
  t.held = {box(Vec3(20 * mm, 20 * mm, body_hz), Vec3::Zero())};
  for (double x : {-pitch, pitch})
    t.held.push_back(box(Vec3(prong_half, prong_half, 0.5 * prong_len), Vec3(x, 0, -body_hz - 0.5 * prong_len)));
  const double hole_half = prong_half + 0.3 * mm + fit.extra_clearance, top = 30 * mm;
  t.fixture = perforated_plate(40 * mm, 40 * mm, 0.0, top, {{-pitch, 0, hole_half, hole_half}, {pitch, 0, hole_half, hole_half}});
  t.fixture_nominal = make_pose(Vec3(0.06, 0.09, 0.0));
  t.fixture_jitter = Vec3(0.015, 0.015, 0.0);
  t.fixture_yaw_jitter = 0.2;
  t.goal_in_fixture = make_pose(Vec3(0, 0, top + body_hz));
  t.axis_in_fixture = -Vec3::UnitZ();
  t.entry = prong_len;
  t.clearance = 0.3 * mm;
  t.lever = std::hypot(pitch, body_hz + prong_len);
  t.feature = Vec3(0, 0, -body_hz - prong_len);
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

#include "cider_bullet/tasks/connector_plugging.hpp"

#include "cider_bullet/fixture_parts.hpp"

namespace cider_bullet {

TaskSpec connector_plugging(const Fit& fit) {
  TaskSpec t;
  t.name = "connector_plugging";
  const double housing = 15 * mm, plug_len = 15 * mm, py = 6 * mm, pz = 4 * mm, gap = 0.2 * mm;
  t.held = {box(Vec3(housing, 12.5 * mm, 12.5 * mm), Vec3::Zero()),
            box(Vec3(0.5 * plug_len, py, pz), Vec3(-housing - 0.5 * plug_len, 0, 0))};
  // canonical x maps to world -z for normal_to_plus_x, so the hole's canonical x half is along z.
  t.fixture = transformed(blind_block(30 * mm, 25 * mm, plug_len + 2 * mm, 10 * mm, {{0, 0, pz + gap + fit.extra_clearance, py + gap + fit.extra_clearance}}),
                          make_pose(Vec3::Zero(), normal_to_plus_x()));
  t.fixture.push_back(box(Vec3(13.5 * mm, 20 * mm, 25 * mm), Vec3(-13.5 * mm, 0, -55 * mm)));
  t.fixture_nominal = make_pose(Vec3(-0.16, 0.06, 0.08));
  t.fixture_jitter = Vec3(0.01, 0.015, 0.01);
  t.fixture_yaw_jitter = 0.15;
  t.goal_in_fixture = make_pose(Vec3(housing, 0, 0));
  t.axis_in_fixture = -Vec3::UnitX();
  t.entry = plug_len;
  t.clearance = gap;
  t.lever = housing + plug_len + py;
  t.feature = Vec3(-housing - plug_len, 0, 0);
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

#include "cider_bullet/tasks/toothbrush_hanging.hpp"

#include "cider_bullet/fixture_parts.hpp"

namespace cider_bullet {

TaskSpec toothbrush_hanging(const Fit& fit) {
  TaskSpec t;
  t.name = "toothbrush_hanging";
  const double tight_aperture_half = 6.5 * mm, aperture_half = tight_aperture_half + fit.extra_clearance, hole_up = 70 * mm, card_half = 1.5 * mm;
  t.held = transformed(perforated_plate(30 * mm, 90 * mm, -card_half, card_half, {{0, hole_up, aperture_half, aperture_half}}),
                       make_pose(Vec3::Zero(), normal_to_minus_y()));
  const double rod_half = 2.5 * mm, rod_len = 70 * mm;
  t.fixture = {box(Vec3(60 * mm, 5 * mm, 60 * mm), Vec3(0, 5 * mm, 0)),
               box(Vec3(rod_half, 0.5 * rod_len, rod_half), Vec3(0, -0.5 * rod_len, 0))};
  t.fixture_nominal = make_pose(Vec3(-0.04, 0.24, 0.25));
  t.fixture_jitter = Vec3(0.015, 0.01, 0.015);
  t.fixture_yaw_jitter = 0.15;
  const double engaged = 35 * mm;
  t.goal_in_fixture = make_pose(Vec3(0, -rod_len + engaged, -hole_up));
  t.axis_in_fixture = Vec3::UnitY();
  t.entry = engaged + card_half;
  t.standoff = 0.07;
  t.press = 0.0;
  t.clearance = tight_aperture_half - rod_half;
  t.lever = hole_up + aperture_half;
  t.feature = Vec3(0, 0, hole_up);
  t.success = SuccessRegion{-0.015, 0.015, tight_aperture_half - rod_half - 0.5 * mm, 0.15};
  widen_for_fit(t, fit);
  return t;
}

}  // namespace cider_bullet

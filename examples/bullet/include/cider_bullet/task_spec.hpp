#pragma once
// A task as data: box geometry, nominal placement and randomisation of the fixture, the seated
// goal pose and the success region. Physics, observations, the scripted operator and the success
// check are shared by every task and read only this description.

#include "cider_bullet/geometry.hpp"

#include <string>
#include <vector>

namespace cider_bullet {

// Where the held object counts as done, measured in the goal frame: `along` is the remaining
// distance to the seated pose along the insertion axis (0 = seated, > 0 = not yet in).
struct SuccessRegion {
  double along_min = -0.003;
  double along_max = 0.0005;  // seated: within 0.5 mm of the seat
  double lateral = 0.001;   // m off the insertion axis
  double rotation = 0.03;   // rad from the goal orientation
};

struct TaskSpec {
  std::string name;
  Boxes held;                           // the held object in its own frame (the driven frame)
  Boxes fixture;                        // the fixture in the fixture frame
  Pose fixture_nominal = Pose::Identity();  // fixture frame in the world
  Vec3 fixture_jitter = Vec3::Zero();   // uniform +- offset of the fixture position per world axis
  double fixture_yaw_jitter = 0;        // uniform +- yaw about world z, rad
  Pose goal_in_fixture = Pose::Identity();  // seated pose of the held object, fixture frame
  Vec3 axis_in_fixture = -Vec3::UnitZ();    // insertion direction (unit), fixture frame
  double entry = 0;       // remaining distance at which the held object first reaches the fixture
  double standoff = 0.05; // remaining distance of the pre-insertion pose, clear of the fixture
  double press = 0.002;   // how far past the seat the operator aims, so that it pushes home
  double clearance = 0;   // smallest per-side clearance of the fit, m
  double lever = 0;       // distance from the held origin to the farthest mating feature, m
  Vec3 feature = Vec3::Zero();  // mating point of the held object (its frame), e.g. prong tips
  SuccessRegion success;
};

// How loose the fits are. Every per-side clearance of a task's fit grows by `extra_clearance` (m),
// and so does its success region: laterally by as much, in rotation by the angle that allows over
// the task's lever arm. 0 gives the tight fits of docs/tasks.md (0.2-1 mm per side, no lead-ins);
// a larger value stands in for the capture range that chamfers and a compliant wrist give a real
// fixture.
struct Fit {
  double extra_clearance = 0.0;
};

// Adds fit.extra_clearance to t.clearance and widens t.success accordingly. Every task calls it
// last: its geometry includes the extra clearance, its clearance and success region are the
// tight fit's.
void widen_for_fit(TaskSpec& t, const Fit& fit);

// Shared scene: the table top is the plane z = 0 and the home frame (start region centre, axes
// of the world) is at this point for every task.
inline Vec3 home_position() { return Vec3(0.0, 0.0, 0.20); }
Boxes table_boxes();

}  // namespace cider_bullet

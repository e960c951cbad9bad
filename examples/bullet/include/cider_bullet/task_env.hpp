#pragma once
// cider::Env for one Bullet task. Action: a 6-D twist in (-1, 1)^6 (linear xyz, angular xyz in
// the home frame's axes) scaled by max_linear_speed / max_angular_speed, applied for 0.1 s.
//
// Observation state (no task id), all in the shared home frame:
//   [0, 3)   held-object position relative to home / 0.1 m
//   [3, 9)   held-object rotation, first two columns of its rotation matrix
//   [9, 12)  linear velocity / max_linear_speed     [12, 15) angular velocity / max_angular_speed
//   [15, 18) wrist force / 10 N                     [18, 21) wrist torque / 1 N m
//   [21, 27) previous executed action
// Perception mode adds:
//   [27, 30) fixture position relative to the gripper (gripper axes) / 0.1 m, noisy
//   [30, 36) fixture rotation relative to the gripper, two columns, noisy
//   [36, 39) held-object position relative to the gripper / 0.1 m, noisy (the grasp offset)
//   [39, 45) held-object rotation relative to the gripper, two columns, noisy
//   [45, 48) held-object bounding half extents / 0.1 m
// Depth mode adds one uint8 camera "wrist_depth" (1 x height x width) instead.
// RGB mode adds two uint8 colour cameras "wrist_1" and "wrist_2" (3 x height x width each, one on
// either side of the gripper; see rgb_views) instead.
//
// Stepping after the episode ended is allowed (the physics simply continues); the step counter
// keeps counting and truncated stays true.

#include "cider_bullet/depth_camera.hpp"
#include "cider_bullet/rgb_camera.hpp"
#include "cider_bullet/rng.hpp"
#include "cider_bullet/task_spec.hpp"
#include "cider_bullet/world.hpp"

#include <cider/core/env.hpp>

#include <functional>
#include <memory>

namespace cider_bullet {

enum class ObservationMode { perception, depth, rgb };

struct TaskEnvConfig {
  ObservationMode mode = ObservationMode::perception;
  DepthCameraConfig camera;
  RgbCameraConfig wrist_1;                                   // RGB mode's views
  RgbCameraConfig wrist_2 = mirrored_wrist_camera();
  int max_episode_steps = 200;
  double max_linear_speed = 0.05;   // m/s at |action| = 1
  double max_angular_speed = 0.4;   // rad/s at |action| = 1
  double perception_position_noise = 0.0005;  // m, standard deviation per axis, every step
  double perception_rotation_noise = 0.002;   // rad, standard deviation per axis, every step
  double start_position_range = 0.02;        // +- m per axis around home
  double start_yaw_range = 0.1;              // +- rad
  double start_tilt_range = 0.03;            // +- rad roll and pitch
  double grasp_position_range = 0.003;       // +- m per axis, gripper relative to the object
  double grasp_yaw_range = 0.03;             // +- rad
  double friction_min = 0.3;
  double friction_max = 0.5;  // above ~0.6 friction wedges a tilted lid on its box ~1 mm deep
  DriveConfig drive;
  void validate() const;  // throws std::invalid_argument naming the field
};

// Where the held object is relative to the seated goal (see SuccessRegion).
struct GoalError {
  double along = 0;               // remaining distance along the insertion axis, m
  Vec3 lateral = Vec3::Zero();    // goal minus object, perpendicular to the axis, world, m
  Vec3 rotation = Vec3::Zero();   // rotation vector from object to goal orientation, world, rad
};

class TaskEnv : public cider::Env {
 public:
  static constexpr int kProprioDim = 27;
  static constexpr int kPerceptionDim = 21;
  static constexpr double kLengthScale = 0.1;  // m per observation unit for positions

  explicit TaskEnv(TaskSpec spec, TaskEnvConfig config = {});
  ~TaskEnv() override;

  cider::ObservationSpec observation_spec() const override;
  int action_dim() const override { return 6; }
  int max_episode_steps() const override { return cfg_.max_episode_steps; }
  std::string name() const override { return spec_.name; }

  // Privileged simulator state, for the scripted operator, tests and rendering.
  const TaskSpec& spec() const { return spec_; }
  const TaskEnvConfig& config() const { return cfg_; }
  const PhysicsWorld& physics() const;
  Pose object_pose() const;
  Pose gripper_pose() const;
  Pose fixture_pose() const { return fixture_; }
  Pose goal_pose() const { return fixture_ * spec_.goal_in_fixture; }
  Vec3 insertion_axis() const { return fixture_.linear() * spec_.axis_in_fixture; }
  GoalError goal_error() const;
  bool in_success_region() const;
  int steps() const { return steps_; }
  Boxes held_world_boxes() const;
  const Boxes& fixture_world_boxes() const { return fixture_boxes_; }  // includes the table
  // Deepest overlap of the held object with the fixture or table (exact box test), m.
  double fixture_penetration() const;
  std::vector<std::uint8_t> depth_image() const;
  // What the colour cameras see: table, fixture, held object and the visual-only gripper fingers
  // (gripper_fingers.hpp), painted with the palette of scene_colours.hpp.
  ColouredBoxes coloured_scene() const;
  // The wrist_1 and wrist_2 colour images (RgbCamera layout), in any observation mode.
  std::vector<std::vector<std::uint8_t>> rgb_views() const;
  // Called after every physics substep, across resets (nullptr removes it).
  void set_substep_callback(std::function<void()> callback);

 protected:
  cider::Observation do_reset(std::uint64_t seed) override;
  cider::StepResult do_step(const cider::Vector& action) override;

 private:
  cider::Observation observe();
  void put_noisy_pose(cider::Vector& state, int at, const Pose& pose);

  TaskSpec spec_;
  TaskEnvConfig cfg_;
  DepthCamera camera_;
  RgbCamera wrist_1_, wrist_2_;
  Boxes fingers_;  // gripper frame
  Vec3 held_half_;
  std::unique_ptr<PhysicsWorld> world_;
  Rng rng_;
  Pose fixture_ = Pose::Identity();
  Pose grasp_ = Pose::Identity();  // gripper in the object frame
  Boxes fixture_boxes_;
  cider::Vector previous_action_ = cider::Vector::Zero(6);
  int steps_ = 0;
  std::function<void()> substep_callback_;
};

}  // namespace cider_bullet

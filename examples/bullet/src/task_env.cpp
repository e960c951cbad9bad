#include "cider_bullet/task_env.hpp"

#include "cider_bullet/gripper_fingers.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cider_bullet {

namespace {

void require(bool ok, const char* field, const std::string& what) {
  if (!ok) throw std::invalid_argument(std::string("TaskEnvConfig.") + field + " " + what);
}

void put(cider::Vector& v, int at, const Vec3& x) { v.segment<3>(at) = x.cast<float>(); }
void put_rotation(cider::Vector& v, int at, const Mat3& R) {
  put(v, at, R.col(0));
  put(v, at + 3, R.col(1));
}

}  // namespace

void TaskEnvConfig::validate() const {
  require(mode == ObservationMode::perception || mode == ObservationMode::depth || mode == ObservationMode::rgb, "mode",
          "is not a known mode");
  require(max_episode_steps >= 1, "max_episode_steps", "must be >= 1");
  require(max_linear_speed > 0 && max_linear_speed <= 0.5, "max_linear_speed", "must be in (0, 0.5] m/s");
  require(max_angular_speed > 0 && max_angular_speed <= 3, "max_angular_speed", "must be in (0, 3] rad/s");
  require(perception_position_noise >= 0, "perception_position_noise", "must be >= 0");
  require(perception_rotation_noise >= 0, "perception_rotation_noise", "must be >= 0");
  require(start_position_range >= 0 && start_position_range <= 0.05, "start_position_range", "must be in [0, 0.05] m");
  require(start_yaw_range >= 0 && start_yaw_range <= 0.5, "start_yaw_range", "must be in [0, 0.5] rad");
  require(start_tilt_range >= 0 && start_tilt_range <= 0.2, "start_tilt_range", "must be in [0, 0.2] rad");
  require(grasp_position_range >= 0 && grasp_position_range <= 0.01, "grasp_position_range", "must be in [0, 0.01] m");
  require(grasp_yaw_range >= 0 && grasp_yaw_range <= 0.2, "grasp_yaw_range", "must be in [0, 0.2] rad");
  require(friction_min >= 0, "friction_min", "must be >= 0");
  require(friction_max >= friction_min, "friction_max", "must be >= friction_min");
  camera.validate();
  wrist_1.validate();
  wrist_2.validate();
  drive.validate();
}

TaskEnv::TaskEnv(TaskSpec spec, TaskEnvConfig config)
    : spec_(std::move(spec)), cfg_((config.validate(), config)), camera_(cfg_.camera),
      wrist_1_(cfg_.wrist_1), wrist_2_(cfg_.wrist_2) {
  if (spec_.held.empty()) throw std::invalid_argument("TaskSpec.held of '" + spec_.name + "' is empty");
  if (spec_.fixture.empty()) throw std::invalid_argument("TaskSpec.fixture of '" + spec_.name + "' is empty");
  if (std::abs(spec_.axis_in_fixture.norm() - 1.0) > 1e-9)
    throw std::invalid_argument("TaskSpec.axis_in_fixture of '" + spec_.name + "' must be a unit vector");
  held_half_ = bounding_half_extents(spec_.held);
  fingers_ = gripper_fingers(spec_.held);
  reset(0);
}

TaskEnv::~TaskEnv() = default;

cider::ObservationSpec TaskEnv::observation_spec() const {
  cider::ObservationSpec s;
  if (cfg_.mode == ObservationMode::perception) {
    s.state_dim = kProprioDim + kPerceptionDim;
  } else if (cfg_.mode == ObservationMode::depth) {
    s.state_dim = kProprioDim;
    s.cameras.push_back(cider::CameraSpec{"wrist_depth", 1, cfg_.camera.height, cfg_.camera.width});
  } else {
    s.state_dim = kProprioDim;
    s.cameras.push_back(cider::CameraSpec{"wrist_1", 3, cfg_.wrist_1.height, cfg_.wrist_1.width});
    s.cameras.push_back(cider::CameraSpec{"wrist_2", 3, cfg_.wrist_2.height, cfg_.wrist_2.width});
  }
  return s;
}

const PhysicsWorld& TaskEnv::physics() const { return *world_; }
Pose TaskEnv::object_pose() const { return world_->held_pose(); }
Pose TaskEnv::gripper_pose() const { return world_->held_pose() * grasp_; }

GoalError TaskEnv::goal_error() const {
  const Pose x = object_pose(), g = goal_pose();
  const Vec3 axis = insertion_axis(), e = g.translation() - x.translation();
  GoalError out;
  out.along = e.dot(axis);
  out.lateral = e - out.along * axis;
  out.rotation = rotation_vector(Quat(g.linear()) * Quat(x.linear()).conjugate());
  return out;
}

bool TaskEnv::in_success_region() const {
  const GoalError e = goal_error();
  const SuccessRegion& s = spec_.success;
  return e.along >= s.along_min && e.along <= s.along_max && e.lateral.norm() <= s.lateral &&
         e.rotation.norm() <= s.rotation;
}

Boxes TaskEnv::held_world_boxes() const { return transformed(spec_.held, object_pose()); }

double TaskEnv::fixture_penetration() const {
  double deepest = 0;
  for (const Box& h : held_world_boxes())
    for (const Box& f : fixture_boxes_) deepest = std::max(deepest, penetration_depth(h, f));
  return deepest;
}

std::vector<std::uint8_t> TaskEnv::depth_image() const {
  Boxes scene = fixture_boxes_;
  append(scene, held_world_boxes());
  std::vector<std::uint8_t> image;
  camera_.render(gripper_pose(), scene, image);
  return image;
}

ColouredBoxes TaskEnv::coloured_scene() const {
  const std::size_t table = table_boxes().size();
  ColouredBoxes scene;
  scene.add(Boxes(fixture_boxes_.begin(), fixture_boxes_.begin() + table), palette::table);
  scene.add(Boxes(fixture_boxes_.begin() + table, fixture_boxes_.end()), palette::fixture);
  scene.add(held_world_boxes(), palette::held);
  scene.add(transformed(fingers_, gripper_pose()), palette::finger);
  return scene;
}

std::vector<std::vector<std::uint8_t>> TaskEnv::rgb_views() const {
  const ColouredBoxes scene = coloured_scene();
  const Pose gripper = gripper_pose();
  std::vector<std::vector<std::uint8_t>> views(2);
  wrist_1_.render(gripper, scene, views[0]);
  wrist_2_.render(gripper, scene, views[1]);
  return views;
}

void TaskEnv::set_substep_callback(std::function<void()> callback) {
  substep_callback_ = std::move(callback);
  world_->set_substep_callback(substep_callback_);
}

cider::Observation TaskEnv::do_reset(std::uint64_t seed) {
  rng_ = Rng(seed);
  const Pose& nominal = spec_.fixture_nominal;
  Vec3 fixture_offset;
  for (int k = 0; k < 3; ++k) fixture_offset[k] = rng_.symmetric(spec_.fixture_jitter[k]);
  const double fixture_yaw = rng_.symmetric(spec_.fixture_yaw_jitter);
  fixture_ = make_pose(nominal.translation() + fixture_offset,
                       Quat(Eigen::AngleAxisd(fixture_yaw, Vec3::UnitZ())) * Quat(nominal.linear()));
  Vec3 start;
  for (int k = 0; k < 3; ++k) start[k] = rng_.symmetric(cfg_.start_position_range);
  const double roll = rng_.symmetric(cfg_.start_tilt_range), pitch = rng_.symmetric(cfg_.start_tilt_range);
  const double yaw = rng_.symmetric(cfg_.start_yaw_range);
  Vec3 grasp_offset;
  for (int k = 0; k < 3; ++k) grasp_offset[k] = rng_.symmetric(cfg_.grasp_position_range);
  grasp_ = make_pose(grasp_offset, 0, 0, rng_.symmetric(cfg_.grasp_yaw_range));
  const double held_friction = rng_.uniform(cfg_.friction_min, cfg_.friction_max);
  const double fixture_friction = rng_.uniform(cfg_.friction_min, cfg_.friction_max);

  fixture_boxes_ = table_boxes();
  append(fixture_boxes_, transformed(spec_.fixture, fixture_));
  world_ = std::make_unique<PhysicsWorld>(cfg_.drive);
  world_->add_static(table_boxes(), fixture_friction);
  world_->add_static(transformed(spec_.fixture, fixture_), fixture_friction);
  world_->set_held(spec_.held, make_pose(home_position() + start, roll, pitch, yaw), held_friction);
  world_->set_substep_callback(substep_callback_);
  previous_action_.setZero(6);
  steps_ = 0;
  return observe();
}

cider::StepResult TaskEnv::do_step(const cider::Vector& action) {
  const Eigen::Vector3d v = action.head<3>().cast<double>() * cfg_.max_linear_speed;
  const Eigen::Vector3d w = action.tail<3>().cast<double>() * cfg_.max_angular_speed;
  world_->control_step(v, w);
  previous_action_ = action;
  ++steps_;
  cider::StepResult r;
  r.observation = observe();
  r.success = in_success_region();
  r.reward = r.success ? 1.0 : 0.0;
  r.terminated = r.success;
  r.truncated = !r.success && steps_ >= cfg_.max_episode_steps;
  r.info["contact_force_N"] = world_->contact_wrench().force.norm();
  r.info["contact_penetration_mm"] = 1e3 * world_->max_contact_penetration();
  return r;
}

void TaskEnv::put_noisy_pose(cider::Vector& state, int at, const Pose& pose) {
  Vec3 dp, dr;
  for (int k = 0; k < 3; ++k) dp[k] = cfg_.perception_position_noise * rng_.normal();
  for (int k = 0; k < 3; ++k) dr[k] = cfg_.perception_rotation_noise * rng_.normal();
  put(state, at, (pose.translation() + dp) / kLengthScale);
  put_rotation(state, at + 3, from_rotation_vector(dr).toRotationMatrix() * pose.linear());
}

cider::Observation TaskEnv::observe() {
  cider::Observation obs;
  const bool perception = cfg_.mode == ObservationMode::perception;
  obs.state.setZero(perception ? kProprioDim + kPerceptionDim : kProprioDim);
  const Pose x = object_pose();
  put(obs.state, 0, (x.translation() - home_position()) / kLengthScale);
  put_rotation(obs.state, 3, x.linear());
  put(obs.state, 9, world_->held_linear_velocity() / cfg_.max_linear_speed);
  put(obs.state, 12, world_->held_angular_velocity() / cfg_.max_angular_speed);
  const Wrench& wrench = world_->contact_wrench();
  put(obs.state, 15, wrench.force / cfg_.drive.max_force);
  put(obs.state, 18, wrench.torque / cfg_.drive.max_torque);
  obs.state.segment<6>(21) = previous_action_;
  if (perception) {
    const Pose gripper_inverse = gripper_pose().inverse();
    put_noisy_pose(obs.state, 27, gripper_inverse * fixture_);
    put_noisy_pose(obs.state, 36, gripper_inverse * x);
    put(obs.state, 45, held_half_ / kLengthScale);
  } else if (cfg_.mode == ObservationMode::depth) {
    obs.images.push_back(depth_image());
  } else {
    obs.images = rgb_views();
  }
  return obs;
}

}  // namespace cider_bullet

#include "cider_bullet/scripted_operator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cider_bullet {

namespace {

constexpr double kGain = 5.0;            // 1/s: half the remaining error per control step
constexpr double kEntryMargin = 0.005;   // m before the entrance where the controller waits
constexpr double kFarLateral = 0.01;     // m: beyond this the controller aligns at the standoff
constexpr double kFarRotation = 0.1;     // rad
constexpr double kInsertSpeed = 0.02;    // m/s along the axis once in contact range

struct Plan {
  OperatorPhase phase;
  double along_target;  // remaining distance the controller steers to
  bool correct_lateral;
};

Plan plan(const TaskSpec& s, const GoalError& e) {
  const double lat = e.lateral.norm(), rot = e.rotation.norm();
  const double tight_lat = std::max(0.3 * s.clearance, 5e-5), tight_rot = tight_lat / s.lever;
  const double jam_lat = 1.5 * s.clearance + 0.5e-3, jam_rot = jam_lat / s.lever;
  if (e.along < s.entry) {
    if (lat > jam_lat || rot > jam_rot) return {OperatorPhase::retreat, s.entry + kEntryMargin, false};
    return {OperatorPhase::insert, -s.press, true};
  }
  if (lat > kFarLateral || rot > kFarRotation) return {OperatorPhase::align, s.standoff, true};
  if (lat > tight_lat || rot > tight_rot) return {OperatorPhase::approach, s.entry + kEntryMargin, true};
  return {OperatorPhase::insert, -s.press, true};
}

Vec3 limit_max_abs(const Vec3& v, double limit) {
  const double m = v.cwiseAbs().maxCoeff();
  return m > limit ? Vec3(v * (limit / m)) : v;
}

}  // namespace

const char* phase_name(OperatorPhase p) {
  switch (p) {
    case OperatorPhase::retreat: return "retreat";
    case OperatorPhase::align: return "align";
    case OperatorPhase::approach: return "approach";
    case OperatorPhase::insert: return "insert";
  }
  return "?";
}

OperatorPhase scripted_phase(const TaskEnv& env) { return plan(env.spec(), env.goal_error()).phase; }

cider::Vector scripted_action(const TaskSpec& s, const TaskEnvConfig& c, const GoalError& e, const Vec3& axis) {
  const Plan p = plan(s, e);
  double along_speed = kGain * (e.along - p.along_target);
  if (e.along < s.entry + kEntryMargin) along_speed = std::clamp(along_speed, -kInsertSpeed, kInsertSpeed);
  Vec3 v = along_speed * axis;
  if (p.correct_lateral) v += kGain * e.lateral;
  const Vec3 w = kGain * e.rotation;
  cider::Vector a(6);
  a.head<3>() = limit_max_abs(v / c.max_linear_speed, 1.0).cast<float>();
  a.tail<3>() = limit_max_abs(w / c.max_angular_speed, 1.0).cast<float>();
  return a;
}

cider::Vector scripted_action(const TaskEnv& env) {
  return scripted_action(env.spec(), env.config(), env.goal_error(), env.insertion_axis());
}

cider::Vector scripted_action(const TaskEnv& env, double noise, Rng& rng) {
  cider::Vector a = scripted_action(env);
  if (noise <= 0) return a;
  const TaskSpec& s = env.spec();
  const double fade = std::clamp((env.goal_error().along - s.entry - kEntryMargin) / s.standoff, 0.0, 1.0);
  for (int i = 0; i < 6; ++i) a[i] += static_cast<float>(noise * fade * rng.normal());
  return a.cwiseMax(-1.f).cwiseMin(1.f);
}

ScriptedOperator::ScriptedOperator(const TaskEnv& env, OperatorConfig config)
    : env_(env), cfg_((config.validate(), config)), rng_(config.seed) {}

void ScriptedOperator::on_reset(const cider::Observation&, std::uint64_t episode_seed) {
  rng_ = Rng(cfg_.seed ^ (episode_seed * 0x9e3779b97f4a7c15ULL));  // every episode reproducible from its seed
  history_.clear();
  best_distance_ = goal_distance(env_);
  since_progress_ = 0;
  remaining_ = 0;
  takeovers_ = 0;
  last_trigger_.clear();
}

double goal_distance(const TaskEnv& env) {
  const GoalError g = env.goal_error();
  return std::abs(g.along) + g.lateral.norm() + env.spec().lever * g.rotation.norm();
}

std::string ScriptedOperator::trigger(bool near_goal) const {
  const Vec3 p = env_.object_pose().translation();
  const DriveConfig& d = env_.config().drive;
  const Vec3 m = Vec3::Constant(cfg_.workspace_margin);
  if ((p.array() < (d.workspace_lo + m).array()).any() || (p.array() > (d.workspace_hi - m).array()).any())
    return "workspace";
  if (env_.physics().contact_wrench().force.norm() > cfg_.force_limit) return "force";
  if (near_goal) return {};
  if (static_cast<int>(history_.size()) > cfg_.stall_steps && (history_.back() - history_.front()).norm() < cfg_.stall_distance)
    return "stall";
  if (since_progress_ > cfg_.progress_steps) return "no progress";
  return {};
}

std::optional<cider::Vector> ScriptedOperator::demonstrate(const cider::Observation&) {
  return scripted_action(env_, cfg_.demo_noise, rng_);
}

std::optional<cider::Vector> ScriptedOperator::intervene(const cider::Observation&, const cider::Vector&) {
  history_.push_back(env_.object_pose().translation());
  while (static_cast<int>(history_.size()) > cfg_.stall_steps + 1) history_.pop_front();
  if (cfg_.always) return scripted_action(env_, cfg_.noise, rng_);
  const double d = goal_distance(env_);
  const bool near_goal = d < cfg_.hand_back_distance;
  if (remaining_ == 0) {
    if (d < best_distance_ - cfg_.progress_distance) {
      best_distance_ = d;
      since_progress_ = 0;
    } else {
      ++since_progress_;
    }
    const std::string why = trigger(near_goal);
    if (!why.empty()) {
      last_trigger_ = why;
      remaining_ = cfg_.takeover_steps;
      ++takeovers_;
    }
  }
  if (remaining_ == 0) return std::nullopt;
  if (near_goal) remaining_ = 1;  // this step, then the policy's turn
  if (--remaining_ == 0) {
    history_.clear();
    best_distance_ = goal_distance(env_);
    since_progress_ = 0;
  }
  return scripted_action(env_, cfg_.noise, rng_);
}

}  // namespace cider_bullet

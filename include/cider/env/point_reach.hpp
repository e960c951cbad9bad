#pragma once
// PointReach: a small plain-C++ task family for tests, examples and smoke tests (no simulator).
//
// A point in the plane moves by 0.1 * action per step (action in (-1, 1)^2), starting near the
// origin. Task k's goal lies at radius 0.6 in the direction angle_k; success is being within
// `tolerance` of it (reward 1, episode terminates). The observation never states the goal: it is
// [position (2), previous action (2), cue (2)], where the cue is a small noisy marker of the task
// (like a fixture seen at a slightly different place). All tasks share the start region and the
// observation layout but demand different motions for similar observations, so a network trained
// on one task overwrites the others unless something preserves them.

#include "cider/core/env.hpp"

#include <cmath>
#include <optional>
#include <random>

namespace cider {

struct PointReachTask {
  double goal_angle = 0;   // radians
  double cue_angle = 0;    // radians; the cue is cue_radius * (cos, sin) + noise
};

struct PointReachConfig {
  double goal_radius = 0.6;
  double tolerance = 0.08;
  double step_size = 0.1;
  double start_spread = 0.1;
  double cue_radius = 0.3;
  double cue_noise = 0.02;
  double workspace = 1.0;
  int max_steps = 40;
};

// The standard family: task k's goal at angle 2 pi k / n (n >= 3 tasks conflict strongly).
inline PointReachTask point_reach_task(int k, int n) {
  if (n <= 0 || k < 0 || k >= n) throw std::invalid_argument("point_reach_task: need 0 <= k < n");
  const double a = 2 * M_PI * k / n;
  return PointReachTask{a, a + 0.5};
}

class PointReach : public Env {
 public:
  explicit PointReach(PointReachTask task, PointReachConfig config = {}, std::string name = "point_reach")
      : task_(task), config_(config), name_(std::move(name)) {
    if (!(config.tolerance > 0) || !(config.step_size > 0) || config.max_steps <= 0)
      throw std::invalid_argument("PointReach: tolerance, step_size and max_steps must be positive");
  }

  ObservationSpec observation_spec() const override { return ObservationSpec{6, {}}; }
  int action_dim() const override { return 2; }
  int max_episode_steps() const override { return config_.max_steps; }
  std::string name() const override { return name_; }

  Eigen::Vector2d goal() const { return config_.goal_radius * Eigen::Vector2d(std::cos(task_.goal_angle), std::sin(task_.goal_angle)); }
  const Eigen::Vector2d& position() const { return position_; }
  const PointReachConfig& config() const { return config_; }

 protected:
  Observation do_reset(std::uint64_t seed) override {
    rng_.seed(seed);
    std::uniform_real_distribution<double> start(-config_.start_spread, config_.start_spread);
    position_ = Eigen::Vector2d(start(rng_), start(rng_));
    previous_action_.setZero();
    steps_ = 0;
    return observe();
  }

  StepResult do_step(const Vector& action) override {
    position_ += config_.step_size * action.cast<double>();
    previous_action_ = action.cast<double>();
    ++steps_;
    StepResult r;
    r.success = (position_ - goal()).norm() < config_.tolerance;
    r.reward = r.success ? 1.0 : 0.0;
    r.terminated = r.success;
    r.truncated = !r.success && steps_ >= config_.max_steps;
    r.info["distance"] = (position_ - goal()).norm();
    r.observation = observe();
    return r;
  }

 private:
  Observation observe() {
    std::normal_distribution<double> noise(0, config_.cue_noise);
    Observation o;
    o.state.resize(6);
    o.state << float(position_.x()), float(position_.y()), float(previous_action_.x()), float(previous_action_.y()),
        float(config_.cue_radius * std::cos(task_.cue_angle) + noise(rng_)),
        float(config_.cue_radius * std::sin(task_.cue_angle) + noise(rng_));
    return o;
  }

  PointReachTask task_;
  PointReachConfig config_;
  std::string name_;
  std::mt19937_64 rng_;
  Eigen::Vector2d position_ = Eigen::Vector2d::Zero(), previous_action_ = Eigen::Vector2d::Zero();
  int steps_ = 0;
};

// Scripted operator for PointReach: knows the goal; demonstrates a noisy straight approach and
// takes over for `takeover_steps` when the policy stalls (no progress over `stall_steps`) or
// leaves the workspace.
class PointReachOperator : public Operator {
 public:
  PointReachOperator(const PointReach& env, std::uint64_t seed, double noise = 0.1, int stall_steps = 8, int takeover_steps = 4)
      : env_(env), seed_(seed), noise_(noise), stall_steps_(stall_steps), takeover_steps_(takeover_steps) {}

  void on_reset(const Observation&, std::uint64_t episode_seed) override {
    rng_.seed(seed_ ^ (episode_seed * 0x9e3779b97f4a7c15ULL));
    best_distance_ = 1e9;
    since_progress_ = 0;
    takeover_left_ = 0;
  }

  std::optional<Vector> demonstrate(const Observation&) override { return expert_action(); }

  std::optional<Vector> intervene(const Observation&, const Vector&) override {
    const double d = (env_.position() - env_.goal()).norm();
    if (d < best_distance_ - 0.02) {
      best_distance_ = d;
      since_progress_ = 0;
    } else {
      ++since_progress_;
    }
    const bool outside = env_.position().cwiseAbs().maxCoeff() > env_.config().workspace;
    if (takeover_left_ == 0 && (since_progress_ >= stall_steps_ || outside)) takeover_left_ = takeover_steps_;
    if (takeover_left_ == 0) return std::nullopt;
    --takeover_left_;
    since_progress_ = 0;
    return expert_action();
  }

 private:
  Vector expert_action() {
    std::normal_distribution<double> n(0, noise_);
    const Eigen::Vector2d to_goal = (env_.goal() - env_.position()) / env_.config().step_size;
    Vector a(2);
    a << float(to_goal.x() + n(rng_)), float(to_goal.y() + n(rng_));
    return a.cwiseMax(-1.f).cwiseMin(1.f);
  }

  const PointReach& env_;
  std::uint64_t seed_;
  std::mt19937_64 rng_;
  double noise_;
  int stall_steps_, takeover_steps_;
  double best_distance_ = 1e9;
  int since_progress_ = 0, takeover_left_ = 0;
};

}  // namespace cider

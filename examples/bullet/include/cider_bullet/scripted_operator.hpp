#pragma once
// The scripted operator that stands in for the human. The controller reads the simulator state
// and recomputes its phase every step (retreat / align at the standoff / approach the entrance /
// insert), so it can take over from any state. The same shared skeleton serves all six tasks; it
// reads only the TaskSpec (goal, axis, entry, standoff, clearance, lever).

#include "cider_bullet/rng.hpp"
#include "cider_bullet/task_env.hpp"

#include <cider/core/env.hpp>
#include <cider/core/config_fields.hpp>

#include <deque>
#include <optional>
#include <string>

namespace cider_bullet {

enum class OperatorPhase { retreat, align, approach, insert };
const char* phase_name(OperatorPhase p);

// The phase the controller is in for the env's current state.
OperatorPhase scripted_phase(const TaskEnv& env);
// The noiseless scripted action for the env's current state, in [-1, 1]^6.
cider::Vector scripted_action(const TaskEnv& env);
// The same controller for a goal error estimated elsewhere (e.g. from an observation); `axis` is
// the insertion direction in the world.
cider::Vector scripted_action(const TaskSpec& spec, const TaskEnvConfig& config, const GoalError& error,
                              const Vec3& axis);
// With Gaussian action noise of standard deviation `noise`, faded out near the fixture so that
// the fit itself is done carefully (noisy demonstrations).
cider::Vector scripted_action(const TaskEnv& env, double noise, Rng& rng);

struct OperatorConfig {
  bool always = false;            // act on every step (demonstrations), not only on triggers
  double noise = 0.0;             // action noise of interventions, see scripted_action
  double demo_noise = 0.2;        // action noise of full demonstrations (demonstrate())
  int stall_steps = 15;           // a stall: less than stall_distance moved over this many steps
  double stall_distance = 0.002;  // m
  double force_limit = 8.0;       // N of contact force on the held object
  double workspace_margin = 0.02; // m inside the drive's workspace box
  int progress_steps = 30;        // no progress: the policy has not brought the held object ...
  double progress_distance = 0.005;  // ... this much closer to the goal (m, see goal_distance) in progress_steps
  int takeover_steps = 20;        // a triggered intervention lasts this many steps
  // m of goal_distance: nearer the goal than this, a stall or a lack of progress does not trigger
  // and a takeover hands control back after its step there, so the policy does the fit itself
  // (the force and workspace triggers stay). 0: the operator steps in anywhere.
  double hand_back_distance = 0.0;
  std::uint64_t seed = 0;         // for the action noise

  // The takeover rules a run's configuration may set ("operator" section of the driver's JSON);
  // `always` and `seed` belong to whoever owns the operator.
  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    using cider::Range;
    v.number("noise", c.noise, Range::closed(0, 1));
    v.number("demo_noise", c.demo_noise, Range::closed(0, 1));
    v.number("stall_steps", c.stall_steps, Range::closed(1, cider::kMaxSteps));
    v.number("stall_distance", c.stall_distance, Range::closed(0, 10));
    v.number("force_limit", c.force_limit, Range::left_open(0, 1e6));
    v.number("workspace_margin", c.workspace_margin, Range::closed(0, 10));
    v.number("progress_steps", c.progress_steps, Range::closed(1, cider::kMaxSteps));
    v.number("progress_distance", c.progress_distance, Range::closed(0, 10));
    v.number("takeover_steps", c.takeover_steps, Range::closed(1, cider::kMaxSteps));
    v.number("hand_back_distance", c.hand_back_distance, Range::closed(0, 10));
  }
  void validate() const { cider::check_config(*this, "OperatorConfig"); }  // throws std::invalid_argument naming the field
};

// How far the held object is from its goal, m: remaining distance along the axis, lateral offset,
// and the rotation error times the task's lever arm.
double goal_distance(const TaskEnv& env);

// cider::Operator for a TaskEnv: intervenes when the policy stalls, makes no progress towards the
// goal, exceeds the force limit or leaves the workspace, then keeps control for takeover_steps
// (or until it has the held object within hand_back_distance of the goal).
// The env must outlive it.
class ScriptedOperator : public cider::Operator {
 public:
  explicit ScriptedOperator(const TaskEnv& env, OperatorConfig config = {});
  void on_reset(const cider::Observation& observation, std::uint64_t episode_seed) override;
  std::optional<cider::Vector> intervene(const cider::Observation& observation, const cider::Vector& proposed) override;
  // The noisy scripted action (demo_noise) for the current state: one step of a demonstration.
  std::optional<cider::Vector> demonstrate(const cider::Observation& observation) override;

  int takeovers() const { return takeovers_; }            // triggered interventions this episode
  const std::string& last_trigger() const { return last_trigger_; }

 private:
  std::string trigger(bool near_goal) const;

  const TaskEnv& env_;
  OperatorConfig cfg_;
  Rng rng_;
  std::deque<Vec3> history_;
  double best_distance_ = 0;  // closest to the goal since the policy last took over
  int since_progress_ = 0;    // policy steps since best_distance_ last improved by progress_distance
  int remaining_ = 0;
  int takeovers_ = 0;
  std::string last_trigger_;
};

}  // namespace cider_bullet

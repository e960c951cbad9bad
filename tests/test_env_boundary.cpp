// Hardening: Env::step refuses a non-finite reward and checks the operator's replacement action
// like the policy's, before anything reaches the simulator.
#include <doctest/doctest.h>

#include "cider/core/env.hpp"
#include "test_util.hpp"

#include <cmath>
#include <limits>

using namespace cider;
using test::contains;
using test::error_of;

namespace {

// A one-dimensional env whose next reward the test sets; counts the actions that reach it.
class ScriptedEnv : public Env {
 public:
  double next_reward = 0;
  int simulated_steps = 0;

  ObservationSpec observation_spec() const override { return {1, {}}; }
  int action_dim() const override { return 2; }
  int max_episode_steps() const override { return 10; }
  std::string name() const override { return "scripted"; }

 protected:
  Observation do_reset(std::uint64_t) override { return {Vector::Zero(1), {}}; }
  StepResult do_step(const Vector&) override {
    ++simulated_steps;
    StepResult r;
    r.observation = {Vector::Zero(1), {}};
    r.reward = next_reward;
    return r;
  }
};

// Replaces every proposal with a fixed action.
class FixedOperator : public Operator {
 public:
  explicit FixedOperator(Vector a) : action(std::move(a)) {}
  std::optional<Vector> intervene(const Observation&, const Vector&) override { return action; }
  Vector action;
};

}  // namespace

TEST_CASE("Env::step refuses a NaN or infinite reward, naming the env") {
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()}) {
    CAPTURE(bad);
    ScriptedEnv env;
    env.reset(1);
    env.next_reward = bad;
    const std::string e = error_of<std::runtime_error>([&] { env.step(Vector::Zero(2)); });
    CHECK(contains(e, "scripted"));
    CHECK(contains(e, "reward"));
  }
  ScriptedEnv env;
  env.reset(1);
  env.next_reward = -2.5;
  CHECK(env.step(Vector::Zero(2)).reward == -2.5);
}

TEST_CASE("Env::step checks the operator's replacement action like the policy's, before the simulator sees it") {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (const Vector& bad : {Vector(Vector::Constant(2, nan)), Vector(Vector::Zero(3)), Vector(Vector::Zero(1))}) {
    CAPTURE(bad.size());
    ScriptedEnv env;
    FixedOperator op(bad);
    env.set_operator(&op);
    env.reset(1);
    const std::string e = error_of<std::invalid_argument>([&] { env.step(Vector::Zero(2)); });
    CHECK(contains(e, "scripted: operator's action"));
    CHECK(env.simulated_steps == 0);
  }
  // A valid replacement is executed (clamped) and marked.
  ScriptedEnv env;
  FixedOperator op(Vector::Constant(2, 3.0f));
  env.set_operator(&op);
  env.reset(1);
  const StepResult r = env.step(Vector::Zero(2));
  CHECK(r.intervened);
  CHECK(r.action == Vector::Constant(2, 1.0f));
  CHECK(env.simulated_steps == 1);
}

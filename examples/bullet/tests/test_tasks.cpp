#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <stdexcept>

using namespace cider_bullet;

namespace {

cider::Vector random_action(Rng& rng) {
  cider::Vector a(6);
  for (int i = 0; i < 6; ++i) a[i] = static_cast<float>(rng.uniform(-1, 1));
  return a;
}

// Runs one episode with the env's operator (if any) over `policy`; returns whether it succeeded.
template <class Policy>
bool run_episode(TaskEnv& env, std::uint64_t seed, Policy&& policy) {
  env.reset(seed);
  for (int t = 0; t < env.max_episode_steps(); ++t) {
    const cider::StepResult r = env.step(policy());
    if (r.terminated || r.truncated) return r.success;
  }
  return false;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}

// Remaining distance of the held object's mating feature to where it sits when seated.
double feature_along(const TaskEnv& env) {
  const Vec3 f = env.spec().feature;
  return (env.goal_pose() * f - env.object_pose() * f).dot(env.insertion_axis());
}

// Physical sanity of the held object relative to its fixture (used under random twists).
struct Sanity {
  double deepest_box_overlap = 0;  // exact box test, m
  double deepest_contact = 0;      // Bullet's reported contact depth, m
  double fastest = 0;              // m/s
  // While the feature stays engaged (at least 3 mm past the entrance since the success):
  double deepest_past_seat = 0;    // how far it went beyond its seat, m (tasks with a seat)
  bool inside = true;
  void substep(const TaskEnv& env) { deepest_box_overlap = std::max(deepest_box_overlap, env.fixture_penetration()); }
  void observe(const TaskEnv& env) {
    deepest_contact = std::max(deepest_contact, env.physics().max_contact_penetration());
    fastest = std::max(fastest, env.physics().held_linear_velocity().norm());
    const double along = feature_along(env);
    inside = inside && along < env.spec().entry - 0.003;
    if (inside && env.spec().press > 0) deepest_past_seat = std::max(deepest_past_seat, -along);
  }
};

Mat3 rotation_from_columns(const cider::Vector& state, int at) {
  const Vec3 a = state.segment<3>(at).cast<double>().normalized();
  Vec3 b = state.segment<3>(at + 3).cast<double>();
  b = (b - b.dot(a) * a).normalized();
  Mat3 R;
  R << a, b, a.cross(b);
  return R;
}

Pose pose_from_observation(const cider::Vector& state, int at) {
  Pose p = Pose::Identity();
  p.translation() = state.segment<3>(at).cast<double>() * TaskEnv::kLengthScale;
  p.linear() = rotation_from_columns(state, at + 3);
  return p;
}

// The scripted controller driven by what a perception-mode policy sees, not by the simulator.
// With `loose`, it enters as soon as it is within 1 mm: noisy estimates never meet the tight
// alignment the privileged operator waits for.
cider::Vector action_from_observation(const TaskEnv& env, const cider::Observation& obs, bool loose) {
  TaskSpec spec = env.spec();
  Pose object = pose_from_observation(obs.state, 0);
  object.translation() += home_position();
  const Pose gripper_fixture = pose_from_observation(obs.state, 27), gripper_object = pose_from_observation(obs.state, 36);
  const Pose fixture = object * gripper_object.inverse() * gripper_fixture;
  const Pose goal = fixture * spec.goal_in_fixture;
  const Vec3 axis = fixture.linear() * spec.axis_in_fixture, e = goal.translation() - object.translation();
  GoalError g;
  g.along = e.dot(axis);
  g.lateral = e - g.along * axis;
  g.rotation = rotation_vector(Quat(goal.linear()) * Quat(object.linear()).conjugate());
  if (loose) spec.clearance = std::max(spec.clearance, 0.003);
  return scripted_action(spec, env.config(), g, axis);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

TEST_CASE("every task has the shared action space, time limit and observation layout") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnv env(spec);
    CHECK(env.action_dim() == 6);
    CHECK(env.max_episode_steps() == 200);
    CHECK(env.observation_spec().state_dim == TaskEnv::kProprioDim + TaskEnv::kPerceptionDim);
    CHECK(env.observation_spec().cameras.empty());
    TaskEnvConfig c;
    c.mode = ObservationMode::depth;
    c.camera.width = 24;
    c.camera.height = 12;
    TaskEnv depth_env(spec, c);
    const cider::ObservationSpec s = depth_env.observation_spec();
    CHECK(s.state_dim == TaskEnv::kProprioDim);
    REQUIRE(s.cameras.size() == 1);
    CHECK(s.cameras[0].pixels() == 24 * 12);
    const cider::Observation& o = depth_env.reset(3);
    REQUIRE(o.images.size() == 1);
    int near_pixels = 0;
    for (std::uint8_t p : o.images[0]) near_pixels += p < 255;
    CHECK(near_pixels > 24 * 12 / 4);  // the camera sees the scene, not the void
    const std::vector<std::uint8_t> first = o.images[0];
    CHECK(depth_env.reset(4).images[0] != first);  // and what it sees depends on the episode
    // start in the shared region around home
    CHECK((env.object_pose().translation() - home_position()).cwiseAbs().maxCoeff() <= 0.02 + 1e-12);
  }
}

TEST_CASE("observations carry no task id: the start proprio looks alike across tasks") {
  for (const TaskSpec& spec : all_tasks()) {
    TaskEnv env(spec);
    const cider::Observation& o = env.reset(11);
    CAPTURE(spec.name);
    CHECK(o.state.head<3>().cwiseAbs().maxCoeff() <= 0.2f + 1e-6f);  // within 2 cm of home (units of 0.1 m)
    CHECK(o.state.segment<6>(21).norm() == 0.0f);
  }
}

TEST_CASE("invalid configuration values throw naming the field") {
  const TaskSpec spec = socket_insertion();
  TaskEnvConfig c;
  c.max_episode_steps = 0;
  CHECK(message_of([&] { TaskEnv e(spec, c); }).find("max_episode_steps") != std::string::npos);
  c = {};
  c.camera.width = 0;
  CHECK(message_of([&] { TaskEnv e(spec, c); }).find("DepthCameraConfig.width") != std::string::npos);
  c = {};
  c.drive.substeps = 0;
  CHECK(message_of([&] { TaskEnv e(spec, c); }).find("DriveConfig.substeps") != std::string::npos);
  c = {};
  c.friction_max = 0.1;
  CHECK(message_of([&] { TaskEnv e(spec, c); }).find("friction_max") != std::string::npos);
  TaskEnv env(spec);
  OperatorConfig oc;
  oc.noise = -1;
  CHECK(message_of([&] { ScriptedOperator op(env, oc); }).find("OperatorConfig.noise") != std::string::npos);
  CHECK(message_of([&] { task_by_name("nope"); }).find("socket_insertion") != std::string::npos);
  CHECK_THROWS_AS(env.step(cider::Vector::Zero(5)), std::invalid_argument);
}

TEST_CASE("same seed and actions give the same trajectory bit for bit") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    for (ObservationMode mode : {ObservationMode::perception, ObservationMode::depth}) {
      TaskEnvConfig c;
      c.mode = mode;
      TaskEnv a(spec, c), b(spec, c);
      Rng ra(5), rb(5);
      a.reset(42);
      b.reset(42);
      b.reset(43);  // a different episode in between must not leak into the next one
      b.reset(42);
      bool same = true;
      for (int t = 0; t < 120 && same; ++t) {
        // scripted first so that contact happens, then random
        const cider::Vector ua = t < 60 ? scripted_action(a) : random_action(ra);
        const cider::Vector ub = t < 60 ? scripted_action(b) : random_action(rb);
        const cider::StepResult x = a.step(ua), y = b.step(ub);
        same = x.observation.state.size() == y.observation.state.size() &&
               std::memcmp(x.observation.state.data(), y.observation.state.data(),
                           sizeof(float) * x.observation.state.size()) == 0 &&
               x.observation.images == y.observation.images && a.object_pose().matrix() == b.object_pose().matrix();
      }
      CHECK(same);
      TaskEnv d(spec, c);
      d.reset(43);
      CHECK(d.object_pose().matrix() != a.object_pose().matrix());
    }
  }
}

TEST_CASE("scripted operator: noisy demonstrations succeed in at least 95 of 100 seeded episodes") {
  for (const TaskSpec& spec : all_tasks()) {
    const auto t0 = std::chrono::steady_clock::now();
    TaskEnv env(spec);
    OperatorConfig oc;
    oc.always = true;
    oc.noise = 0.2;
    oc.seed = 7;
    ScriptedOperator op(env, oc);
    env.set_operator(&op);
    int successes = 0, steps = 0;
    for (std::uint64_t seed = 1000; seed < 1100; ++seed) {
      successes += run_episode(env, seed, [&] { return cider::Vector::Zero(6); });
      steps += env.steps();
    }
    std::cout << spec.name << ": operator " << successes << "/100, mean steps " << steps / 100.0 << ", "
              << seconds_since(t0) << " s\n";
    CAPTURE(spec.name);
    CHECK(successes >= 95);
  }
}

TEST_CASE("uniformly random actions succeed in at most 5 of 100 seeded episodes") {
  for (const TaskSpec& spec : all_tasks()) {
    const auto t0 = std::chrono::steady_clock::now();
    TaskEnv env(spec);
    Rng rng(99);
    int successes = 0;
    for (std::uint64_t seed = 2000; seed < 2100; ++seed) successes += run_episode(env, seed, [&] { return random_action(rng); });
    std::cout << spec.name << ": random " << successes << "/100, " << seconds_since(t0) << " s\n";
    CAPTURE(spec.name);
    CHECK(successes <= 5);
  }
}

TEST_CASE("after success, 100 steps of random twists neither penetrate, explode nor tunnel") {
  // Penetration is checked with the exact box test after every physics substep, so a wall that
  // tunnels through material between control steps would still be caught.
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnv env(spec);
    Rng rng(3);
    Sanity worst;
    env.set_substep_callback([&] { worst.substep(env); });
    int seated = 0;
    for (std::uint64_t seed = 3000; seed < 3050; ++seed) {
      seated += run_episode(env, seed, [&] { return scripted_action(env); });
      worst.inside = true;
      for (int t = 0; t < 100; ++t) {
        env.step(random_action(rng));
        worst.observe(env);
      }
    }
    std::cout << spec.name << ": after success, box overlap max " << 1e3 * worst.deepest_box_overlap
              << " mm, contact depth max " << 1e3 * worst.deepest_contact << " mm, speed max " << worst.fastest
              << " m/s, past seat " << 1e3 * worst.deepest_past_seat << " mm\n";
    CHECK(seated == 50);
    CHECK(worst.deepest_box_overlap <= 0.001);
    CHECK(worst.deepest_contact <= 0.001);
    CHECK(worst.fastest < 0.5);
    CHECK(worst.deepest_past_seat <= 0.001);
  }
}

TEST_CASE("the operator takes over mid-episode and finishes from where the policy left it") {
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    TaskEnv env(spec);
    Rng rng(17);
    int successes = 0;
    for (std::uint64_t seed = 4000; seed < 4020; ++seed) {
      env.reset(seed);
      for (int t = 0; t < 40; ++t) env.step(random_action(rng));
      bool done = false;
      for (int t = 40; t < env.max_episode_steps() && !done; ++t) done = env.step(scripted_action(env)).success;
      successes += done;
    }
    CHECK(successes >= 19);
  }
}

TEST_CASE("the operator intervenes on a stall, on excess force, without progress and outside the workspace") {
  const TaskSpec spec = socket_insertion();
  TaskEnv env(spec);
  ScriptedOperator op(env);
  env.set_operator(&op);

  env.reset(1);
  int first = -1;
  for (int t = 0; t < 40 && first < 0; ++t)
    if (env.step(cider::Vector::Zero(6)).intervened) first = t;
  CHECK(first == 15);  // OperatorConfig::stall_steps
  CHECK(op.last_trigger() == "stall");

  env.reset(2);
  cider::Vector down = cider::Vector::Zero(6);
  down[2] = -1;
  std::string trig;
  for (int t = 0; t < 100 && trig.empty(); ++t)
    if (env.step(down).intervened) trig = op.last_trigger();
  CHECK(trig == "force");  // pressing on the socket block or the table

  env.reset(3);
  cider::Vector up = cider::Vector::Zero(6);
  up[2] = 1;  // moving away from the goal: never a stall, no contact, the workspace top is 46 steps away
  first = -1;
  for (int t = 0; t < 45 && first < 0; ++t)
    if (env.step(up).intervened) first = t;
  CHECK(first == 30);  // OperatorConfig::progress_steps
  CHECK(op.last_trigger() == "no progress");

  OperatorConfig patient;
  patient.progress_steps = 1000;
  ScriptedOperator patient_op(env, patient);
  env.set_operator(&patient_op);
  env.reset(3);
  cider::Vector out = cider::Vector::Zero(6);
  out[0] = 1;
  trig.clear();
  for (int t = 0; t < 200 && trig.empty(); ++t)
    if (env.step(out).intervened) trig = patient_op.last_trigger();
  CHECK(trig == "workspace");
  env.set_operator(&op);

  env.reset(4);
  Rng rng(1);
  bool any = false;
  for (int t = 0; t < 10; ++t) any |= env.step(random_action(rng)).intervened;
  CHECK_FALSE(any);  // a moving, contact-free policy is left alone
  CHECK(op.takeovers() == 0);
}

TEST_CASE("the operator hands the last part of the approach back to the policy") {
  const TaskSpec spec = socket_insertion();
  TaskEnv env(spec);
  OperatorConfig near_rules;
  near_rules.hand_back_distance = 10.0;  // m: every state counts as near the goal
  ScriptedOperator near_op(env, near_rules);
  ScriptedOperator op(env);

  // Near the goal a stall and a lack of progress do not trigger.
  env.set_operator(&near_op);
  env.reset(1);
  bool any = false;
  for (int t = 0; t < 60; ++t) any |= env.step(cider::Vector::Zero(6)).intervened;
  CHECK_FALSE(any);
  CHECK(near_op.takeovers() == 0);

  // The force trigger stays; each takeover it starts near the goal lasts one step, where the
  // default operator keeps control for takeover_steps.
  cider::Vector down = cider::Vector::Zero(6);
  down[2] = -1;
  for (ScriptedOperator* o : {&near_op, &op}) {
    env.set_operator(o);
    env.reset(2);
    int intervened = 0;
    for (int t = 0; t < 100; ++t) intervened += env.step(down).intervened;
    CAPTURE(intervened);
    REQUIRE(o->takeovers() >= 1);
    CHECK(o->last_trigger() == "force");
    if (o == &near_op) CHECK(intervened == o->takeovers());
    else CHECK(intervened > o->takeovers());
  }

  // A takeover started far from the goal ends once the held object is within the distance.
  env.set_operator(nullptr);
  env.reset(3);
  const double start = goal_distance(env);
  OperatorConfig handing_back;
  handing_back.hand_back_distance = start - 0.01;
  handing_back.stall_steps = 2;
  handing_back.takeover_steps = 1000;  // only the hand-back ends it
  ScriptedOperator hand_op(env, handing_back);
  env.set_operator(&hand_op);
  env.reset(3);
  for (int t = 0; t < 60 && !env.step(cider::Vector::Zero(6)).intervened;) ++t;
  REQUIRE(hand_op.takeovers() == 1);
  bool handed_back = false;
  for (int t = 0; t < 150 && !handed_back; ++t) {
    const bool near = goal_distance(env) < handing_back.hand_back_distance;
    const bool intervened = env.step(cider::Vector::Zero(6)).intervened;
    if (near) {
      CHECK(intervened);  // the operator's step inside the distance ...
      handed_back = !env.step(cider::Vector::Zero(6)).intervened;  // ... and then the policy's
    }
  }
  CHECK(handed_back);
  CHECK(hand_op.takeovers() == 1);
  env.set_operator(nullptr);
}

TEST_CASE("tasks conflict: alike start observations, different operator actions") {
  const std::vector<TaskSpec> tasks = all_tasks();
  const int n = static_cast<int>(tasks.size()), seeds = 20, horizon = 30;
  Eigen::MatrixXd action_gap = Eigen::MatrixXd::Zero(n, n);
  double proprio_gap = 0;
  for (int s = 0; s < seeds; ++s) {
    std::vector<std::vector<cider::Vector>> actions(n);
    std::vector<cider::Vector> start(n);
    for (int i = 0; i < n; ++i) {
      TaskEnv env(tasks[i]);
      start[i] = env.reset(static_cast<std::uint64_t>(s)).state.head<9>();
      for (int t = 0; t < horizon; ++t) {
        actions[i].push_back(scripted_action(env));
        env.step(actions[i].back());
      }
    }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        proprio_gap = std::max(proprio_gap, static_cast<double>((start[i] - start[j]).norm()));
        for (int t = 0; t < horizon; ++t) action_gap(i, j) += (actions[i][t] - actions[j][t]).norm() / (seeds * horizon);
      }
  }
  std::cout << "mean operator action distance between tasks over the first " << horizon << " steps:\n"
            << action_gap << "\n";
  CHECK(proprio_gap == doctest::Approx(0.0));  // same seed: same start pose for every task
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      CAPTURE(tasks[i].name);
      CAPTURE(tasks[j].name);
      CHECK(action_gap(i, j) > 0.3);
    }
}

TEST_CASE("perception observations suffice: the controller driven by them alone succeeds") {
  // Without perception noise the observation determines the task state: the controller fed only
  // with the decoded observation must do as well as the privileged one. With the default noise
  // (and entering loosely) it is reported, not asserted: a reactive controller follows the noise.
  for (const TaskSpec& spec : all_tasks()) {
    CAPTURE(spec.name);
    int successes[2] = {0, 0};
    for (int noisy = 0; noisy < 2; ++noisy) {
      TaskEnvConfig c;
      if (!noisy) c.perception_position_noise = c.perception_rotation_noise = 0;
      TaskEnv env(spec, c);
      for (std::uint64_t seed = 5000; seed < 5020; ++seed) {
        env.reset(seed);
        cider::StepResult r;
        for (int t = 0; t < env.max_episode_steps() && !r.terminated; ++t)
          r = env.step(action_from_observation(env, env.last_observation(), noisy == 1));
        successes[noisy] += r.success;
      }
    }
    std::cout << spec.name << ": observation-driven controller " << successes[0] << "/20 without noise, "
              << successes[1] << "/20 with the default perception noise\n";
    CHECK(successes[0] == 20);
  }
}

TEST_CASE("wrist wrench: pressing down reads about the drive's force limit, upwards") {
  TaskEnv env(chip_tray_placement());
  env.reset(8);
  cider::Vector down = cider::Vector::Zero(6);
  down[2] = -1;
  cider::StepResult r;
  for (int t = 0; t < 60; ++t) r = env.step(down);  // the tray lands on its frame or the table and presses
  const cider::Vector& s = r.observation.state;
  CHECK(s[17] == doctest::Approx(1.0).epsilon(0.05));   // +z force / 10 N
  CHECK(std::abs(s[15]) < 0.2f);
  CHECK(std::abs(s[16]) < 0.2f);
  CHECK(r.info.at("contact_force_N") == doctest::Approx(10.0).epsilon(0.05));
}

// User guide, section 10: the human-in-the-loop training loop, with a checkpoint and a resume.
#include <cider/algo/config_json.hpp>
#include <cider/env/point_reach.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>

using namespace cider;

// Forwards every call to another operator and counts its takeovers, as a bridge to a real
// teleoperation device would log them.
class CountingOperator : public Operator {
 public:
  explicit CountingOperator(Operator& inner) : inner_(inner) {}
  void on_reset(const Observation& obs, std::uint64_t episode_seed) override { inner_.on_reset(obs, episode_seed); }
  std::optional<Vector> intervene(const Observation& obs, const Vector& proposed) override {
    std::optional<Vector> a = inner_.intervene(obs, proposed);
    takeovers += a.has_value();
    return a;
  }
  std::optional<Vector> demonstrate(const Observation& obs) override { return inner_.demonstrate(obs); }
  long long takeovers = 0;

 private:
  Operator& inner_;
};

RlpdConfig small_learner() {
  RlpdConfig c;
  c.model.trunk_features = 64;
  c.model.actor_trunk.hidden = {64, 64};
  c.model.critic_mlp.hidden = {64, 64};
  c.batch_size = 128;
  c.target_entropy = -1.0;  // 2-D actions
  return c;
}

TrainerConfig trainer_config(long long budget, bool last_session) {
  TrainerConfig t;           // 15 demonstrations, evaluation >= 90% twice in a row to stop
  t.max_env_steps = budget;
  t.restore_best = last_session;  // a session to be continued must not hand over its best parameters
  t.eval_interval = 250;     // env steps between deterministic evaluations
  t.eval_episodes = 20;
  t.log_interval = 500;      // env steps between progress points
  t.checkpoint_dir = "ckpt";  // at the first episode end after every checkpoint_interval (5000) steps, and when run() ends
  return t;
}

int main() {
  const std::uint64_t seed = 1;
  std::filesystem::remove_all("ckpt");  // start fresh
  StreamProgress progress(std::cerr);  // progress lines on stderr; without a sink the trainer is silent

  // First session: stopped after 300 env steps (the budget), checkpoint written.
  long long steps_before = 0, interventions_before = 0;
  {
    PointReach env(point_reach_task(0, 3));
    PointReachOperator scripted(env, derive_seed(seed, 99, 0));
    CountingOperator op(scripted);
    Rlpd<float> learner(env.observation_spec(), env.action_dim(), small_learner(), seed);
    OnlineTrainer<float> trainer(env, &op, learner, trainer_config(300, false), seed, &progress);
    const TrainerState& s = trainer.run();
    std::printf("session 1: %lld env steps, %lld episodes, %lld interventions, demo buffer %lld\n", s.env_steps, s.episodes,
                s.interventions, (long long)trainer.demo().size());
    if (s.interventions != op.takeovers) return 1;  // every takeover was counted as an intervention
    steps_before = s.env_steps;
    interventions_before = s.interventions;
  }

  // Second session: objects built the same way, state restored, then trained up to 2000 env steps.
  PointReach env(point_reach_task(0, 3));
  PointReachOperator scripted(env, derive_seed(seed, 99, 0));
  CountingOperator op(scripted);
  Rlpd<float> learner(env.observation_spec(), env.action_dim(), small_learner(), seed);
  OnlineTrainer<float> trainer(env, &op, learner, trainer_config(2000, true), seed, &progress);
  trainer.resume("ckpt");
  if (trainer.state().env_steps != steps_before) return 1;
  const TrainerState& s = trainer.run();
  std::printf("session 2: %lld env steps, solved %s at %lld, last evaluation %.2f, %.1f s in all\n", s.env_steps,
              s.solved ? "yes" : "no", s.solved_at, s.curve.back().success, s.wall_seconds);
  for (const EvalPoint& p : s.curve) std::printf("  eval at %5lld: %.2f\n", p.env_steps, p.success);

  // The deployable policy (encoder + actor, deterministic) on 20 fresh episodes. evaluate() detaches
  // the operator while it runs; unlike trainer.evaluate_now() it leaves the trainer's state alone.
  PolicyRunner<float> deployed(learner.model().encoder, learner.model().policy, learner.model().store);
  const EvalResult r = evaluate(env, [&](const Observation& o) { return deployed.act(o, true); }, 20, /*seed=*/12345);
  std::printf("held-out evaluation: %d/%d, mean length %.1f\n", r.successes, r.episodes, r.mean_length);

  // The learning itself: test_rlpd asserts that this setup (seed, operator, networks) solves the task.
  const bool continued = s.env_steps > steps_before && s.interventions - interventions_before == op.takeovers;
  return continued && s.solved && r.success_rate() >= 0.8 ? 0 : 1;
}

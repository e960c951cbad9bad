// User guide, section 9: the single-task RLPD learner on replay buffers you fill yourself.
#include <cider/algo/config_json.hpp>
#include <cider/env/point_reach.hpp>

#include <cmath>
#include <cstdio>

using namespace cider;

int main() {
  PointReach env(point_reach_task(0, 3));  // task 0 of the 3-task family
  PointReachOperator op(env, /*seed=*/7);

  // Two buffers of the same spec: operator data (demo) and the policy's own data (online).
  ReplayBuffer demo(env.observation_spec(), env.action_dim(), /*capacity=*/10000);
  ReplayBuffer online(env.observation_spec(), env.action_dim(), /*capacity=*/10000);

  // Five operator demonstrations. Store s.action, the action actually executed (clamped).
  for (std::uint64_t episode = 0; episode < 5; ++episode) {
    Observation obs = env.reset(episode);
    op.on_reset(obs, episode);
    for (bool done = false; !done;) {
      const StepResult s = env.step(*op.demonstrate(obs));
      demo.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, /*intervened=*/true);
      done = s.terminated || s.truncated;
      obs = s.observation;
    }
  }

  // The paper's settings, with narrower networks and a smaller batch for this example.
  RlpdConfig config;
  config.model.trunk_features = 32;
  config.model.actor_trunk.hidden = {32, 32};
  config.model.critic_mlp.hidden = {32, 32};
  config.batch_size = 64;
  config.target_entropy = -1.0;  // the default -3.5 is the paper's, for 6-D actions
  Rlpd<float> learner(env.observation_spec(), env.action_dim(), config, /*seed=*/1);

  // The policy's own episodes, one learner step per env step.
  PolicyRunner<float> runner(learner.model().encoder, learner.model().policy, learner.model().store, /*seed=*/2);
  RlpdStats stats;
  for (std::uint64_t episode = 100; online.size() < 400; ++episode) {
    Observation obs = env.reset(episode);
    for (bool done = false; !done;) {
      const StepResult s = env.step(runner.act(obs, /*deterministic=*/false));
      online.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, s.intervened);
      done = s.terminated || s.truncated;
      obs = s.observation;
      stats = learner.step(online, demo);  // 2 critic updates + 1 actor/temperature update
    }
  }
  std::printf("critic loss %.4f  actor loss %.4f  alpha %.5f  entropy %.2f  Q %.3f\n", stats.critic_loss, stats.actor_loss,
              stats.temperature, stats.entropy, stats.q_mean);

  // Symmetric sampling by hand: half of a batch from each buffer.
  Batch<float> batch;
  batch.resize(env.observation_spec(), env.action_dim(), 64);
  std::mt19937_64 rng(3);
  sample_symmetric(online, demo, batch, rng);

  // The configuration as JSON: every field is written; reading rejects unknown fields.
  json j = to_json(config);
  j["gamma"] = 0.99;
  const RlpdConfig back = rlpd_config_from_json(j);
  bool typo_rejected = false;
  try {
    rlpd_config_from_json(json{{"gama", 0.99}});
  } catch (const std::runtime_error& e) {
    typo_rejected = true;
    std::printf("rejected: %s\n", e.what());  // rlpd: unknown field 'gama'
  }

  const bool trained =
      std::isfinite(stats.critic_loss) && std::isfinite(stats.actor_loss) && stats.temperature > 0 && stats.q_mean > 0;
  const bool json_ok = back.gamma == 0.99 && back.model.actor_trunk.hidden == config.model.actor_trunk.hidden && typo_rejected;
  const bool ok = trained && json_ok && RlpdConfig{}.gamma == 0.96;
  return ok ? 0 : 1;
}

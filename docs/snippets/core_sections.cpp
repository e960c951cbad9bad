// User guide, sections 5-8: parameter groups, target networks, routing, checkpoints and a custom Env.
// The guide shows each function; main() runs them all.
#include <cider/core/params.hpp>

void params_example() {
  cider::ParamStore<float> store;
  const cider::ParamRef w = store.add("actor", "head.weight", 6, 256);  // zero-initialised
  store.value(w).setRandom();                                          // Eigen::Map, 6 x 256
  const int actor = store.require_group("actor");                      // or find_group (-1 if absent)
  store.values(actor) *= 0.5f;                                         // the whole group, one vector
  store.zero_grad(actor);
  const cider::GroupMask mask = store.mask_of({"actor"});
  (void)mask;
}

#include <cider/nn/critic.hpp>
#include <cider/optim/polyak.hpp>

#include <random>

void target_example() {
  using namespace cider;
  ParamStore<float> store;
  std::mt19937_64 rng(0);
  const CriticEnsemble<float> critic(store, "critic", 256, 6, CriticConfig{}, rng);
  const CriticEnsemble<float> critic_target(store, "critic_target", 256, 6, CriticConfig{}, rng);
  const int online = store.require_group("critic"), target = store.require_group("critic_target");
  store.copy_values(online, target);                // start equal
  // ... after each critic update:
  polyak_update(store, online, target, 0.005);      // target <- 0.995 target + 0.005 online
}

#include <cider/autodiff/tape.hpp>
#include <cider/optim/adam.hpp>
#include <cider/routing/router_json.hpp>

#include <iostream>

void routing_example(cider::ParamStore<float>& store) {  // store has groups encoder, actor, critic, temperature
  using namespace cider;
  GradientRouter router = GradientRouter::preset("default");
  router.allow(streams::actor, groups::encoder);          // now the same as "both"
  const GroupMask critic_mask = router.mask(streams::critic, store);  // throws for a group the store lacks
  Adam<float> critic_adam(store, critic_mask, AdamConfig{3e-4, 0.9, 0.999, 1e-8});
  Tape<float> critic_tape;

  critic_tape.reset(critic_mask);
  // ... build the critic loss on critic_tape, then:
  // critic_tape.backward(loss);
  RoutingReport report;
  report.record(streams::critic, store);  // gradient norm per group, before step() zeroes them
  critic_adam.step(store);

  std::cout << router_to_json(router).dump() << "\n"   // {"actor":["actor","encoder"],"critic":[...],...}
            << routing_report_to_json(report).dump() << "\n";
  const GradientRouter same = router_from_json(json::parse(R"({"critic": ["encoder", "critic"]})"));
  const GradientRouter frozen = router_from_json(json("frozen"));  // a preset name works too
  (void)same, (void)frozen;
}

#include <cider/data/model_checkpoint.hpp>

void checkpoint_example(cider::ParamStore<float>& store, cider::Adam<float>& critic_adam, cider::Adam<float>& actor_adam) {
  using namespace cider;
  save_checkpoint("run/ckpt", store, {{"critic", &critic_adam}, {"actor", &actor_adam}}, json{{"step", 1000}});
  // Later, into a model built the same way:
  const json meta = load_checkpoint("run/ckpt", store, {{"critic", &critic_adam}, {"actor", &actor_adam}});
  const long step = meta.at("step").get<long>();
  (void)step;
}

#include <cider/data/model_checkpoint.hpp>

#include <cstdint>

void custom_checkpoint(cider::ParamStore<float>& store, std::int64_t& episodes) {
  using namespace cider;
  CheckpointWriter writer("run/ckpt");
  add_params(writer, store);
  writer.add_scalar("counters/episodes", episodes);      // any name outside params/ and optim/
  writer.meta()["task"] = "socket_insertion";
  writer.commit();

  const CheckpointReader reader("run/ckpt");             // reads and validates everything
  CheckpointRestore restore(reader);
  stage_params(restore, store);                           // staged: checked and copied aside
  const std::int64_t restored = reader.scalar<std::int64_t>("counters/episodes");
  restore.on_commit([&episodes, restored] { episodes = restored; });
  restore.commit();                                       // only now does anything change
}

#include <cider/core/env.hpp>

#include <cmath>
#include <optional>

// A 1-D point that must reach x = 0.5; the operator takes over when the policy pushes outwards.
class Reach1D : public cider::Env {
 public:
  cider::ObservationSpec observation_spec() const override { return {1, {}}; }
  int action_dim() const override { return 1; }
  int max_episode_steps() const override { return 50; }
  std::string name() const override { return "reach1d"; }

 protected:
  cider::Observation do_reset(std::uint64_t seed) override {
    x_ = -0.5f + 0.1f * float(seed % 10) / 10.f;
    steps_ = 0;
    return observe();
  }
  cider::StepResult do_step(const cider::Vector& action) override {
    x_ += 0.1f * action(0);
    cider::StepResult r;
    r.observation = observe();
    r.success = std::abs(x_ - 0.5f) < 0.05f;
    r.reward = r.success ? 1.0 : 0.0;
    r.terminated = r.success;
    r.truncated = !r.success && ++steps_ >= max_episode_steps();
    return r;
  }

 private:
  cider::Observation observe() const {
    cider::Observation o;
    o.state = cider::Vector::Constant(1, x_);
    return o;
  }
  float x_ = 0;
  int steps_ = 0;
};

class Nudger : public cider::Operator {
 public:
  std::optional<cider::Vector> intervene(const cider::Observation& obs, const cider::Vector& proposed) override {
    if (obs.state(0) < 0.5f && proposed(0) < 0) return demonstrate(obs);
    return std::nullopt;
  }
  std::optional<cider::Vector> demonstrate(const cider::Observation& obs) override {
    return cider::Vector::Constant(1, obs.state(0) < 0.5f ? 1.f : -1.f);
  }
};

int run_episode() {
  Reach1D env;
  Nudger op;
  env.set_operator(&op);
  cider::Observation obs = env.reset(/*seed=*/3);
  int interventions = 0;
  for (bool done = false; !done;) {
    const cider::StepResult r = env.step(cider::Vector::Constant(1, obs.state(0) > 0 ? 0.5f : -0.5f));
    interventions += r.intervened;
    done = r.terminated || r.truncated;
    obs = r.observation;
  }
  return interventions;
}

#include <cider/algo/actor_critic.hpp>

#include <cstdio>

int main() {
  using namespace cider;
  params_example();
  target_example();

  // A store with the groups routing_example expects (and the targets, which no stream updates).
  ActorCritic<float> model(ObservationSpec{6, {}}, 2, ActorCriticConfig{}, /*seed=*/1);
  routing_example(model.store);

  Adam<float> critic_adam(model.store, model.store.mask_of({"critic"})), actor_adam(model.store, model.store.mask_of({"actor"}));
  checkpoint_example(model.store, critic_adam, actor_adam);
  std::int64_t episodes = 12;
  custom_checkpoint(model.store, episodes);

  const int interventions = run_episode();
  std::printf("interventions in the Reach1D episode: %d\n", interventions);
  return episodes == 12 && interventions > 0 ? 0 : 1;
}

#pragma once
// Finetune+EWC (the paper's baseline appendix) as StageHooks for InteractiveDistillation with
// distill = false (plain Finetune otherwise):
//   after_training(k)  the diagonal Fisher of log pi for the actor group is estimated on the
//                      finished task's data (the trainer's online buffer and demo buffer, as the
//                      paper's table says: "demo buffer + replay buffer"; interventions, being in
//                      both, count twice) and (F_k, theta*_k) is added to the penalty, which is
//                      saved under <run_dir>/ewc so that a resumed run keeps it;
//   before_stage(k)    the penalty over tasks < k is installed as the learner's actor gradient
//                      hook (lambda / |theta| sum_t F_t (theta - theta*_t)^2 added to the actor loss).
// Usage: method.set_hooks(ewc_stage_hooks(std::make_shared<EwcPenalty<T>>(1.0), EwcConfig{}, seed));
// the penalty (lambda = 1 in the paper) may be kept and inspected: last_value() is the penalty at
// the last actor update.

#include "cider/algo/interactive_distillation.hpp"
#include "cider/baselines/ewc_penalty.hpp"

#include <filesystem>
#include <memory>

namespace cider {

struct EwcConfig {
  FisherConfig fisher;                // 1000 minibatches of 256 states
  std::string group = groups::actor;  // the parameters the penalty covers
};

template <class T>
StageHooks<T> ewc_stage_hooks(std::shared_ptr<EwcPenalty<T>> penalty, EwcConfig config, std::uint64_t seed) {
  if (!penalty) throw std::invalid_argument("ewc_stage_hooks: no penalty given");
  config.fisher.validate();
  auto state_dir = [](const InteractiveDistillation<T>& m) { return m.archives().root().parent_path() / "ewc"; };
  StageHooks<T> hooks;
  hooks.before_stage = [penalty, config, state_dir](InteractiveDistillation<T>& method, std::size_t k) {
    if (method.config().distill)
      throw std::invalid_argument("Finetune+EWC: ContinualConfig::distill must be false (EWC replaces distillation)");
    const auto dir = state_dir(method);
    if (penalty->tasks() < k && std::filesystem::exists(dir / "manifest.json")) penalty->load(dir);
    penalty->truncate(k);  // a stage interrupted after its Fisher was saved is being rerun
    if (penalty->tasks() != k)
      throw std::runtime_error("Finetune+EWC: stage " + std::to_string(k) + " starts with penalties for " +
                               std::to_string(penalty->tasks()) + " finished tasks (missing " + (dir / "manifest.json").string() + "?)");
    method.learner().set_actor_gradient_hook(penalty->gradient_hook(config.group));
  };
  hooks.after_training = [penalty, config, seed, state_dir](InteractiveDistillation<T>& method, std::size_t k, OnlineTrainer<T>& trainer) {
    ActorCritic<T>& m = method.learner().model();
    const int g = m.store.require_group(config.group);
    VectorX<T> fisher = fisher_diagonal(m.encoder, m.policy, m.store, g, {&trainer.online(), &trainer.demo()}, config.fisher,
                                        derive_seed(seed, seed_streams::ewc_fisher, k));
    penalty->add_task(std::move(fisher), m.store.values(g));
    penalty->save(state_dir(method));
  };
  return hooks;
}

}  // namespace cider

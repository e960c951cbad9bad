#pragma once
// Finetune+EWC (the paper's baseline appendix): a Regulariser for the continual stage loop.
//   begin_stage(k)   the penalty over tasks < k is installed as the learner's actor gradient hook
//                    (lambda / |theta| sum_t F_t (theta - theta*_t)^2 added to the actor loss);
//   end_training(k)  the diagonal Fisher of log pi for the actor group is estimated on the
//                    finished task's data (the trainer's online buffer and demo buffer, as the
//                    paper's table says: "demo buffer + replay buffer"; interventions, being in
//                    both, count twice) and (F_k, theta*_k) is added to the penalty, which is
//                    saved under <run_dir>/ewc so that a resumed run keeps it.
// methods::ewc (methods.hpp) composes it alone; a retention objective may be composed with it.
// Its penalty (lambda = 1 in the paper) may be inspected: penalty().last_value() is the penalty
// at the last actor update.

#include "cider/continual/continual_method.hpp"
#include "cider/continual/ewc_penalty.hpp"
#include "cider/detail/seed.hpp"

#include <filesystem>
#include <string>

namespace cider {

struct EwcConfig {
  double lambda = 1.0;
  FisherConfig fisher;                // 1000 minibatches of 256 states
  std::string group = groups::actor;  // the parameters the penalty covers

  // The JSON names are those of the driver's "ewc" section.
  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("lambda", c.lambda, Range::closed(0, 1e12));
    v.number("fisher_minibatches", c.fisher.minibatches, FisherConfig::kMinibatches);
    v.number("fisher_batch", c.fisher.batch, FisherConfig::kBatch);
    v.omit_if("group", c.group, std::string(groups::actor));
  }
  void validate(const std::string& where = "EwcConfig") const { check_config(*this, where); }
};

template <class T>
class EwcRegulariser : public Regulariser<T> {
 public:
  explicit EwcRegulariser(EwcConfig config = {}) : config_((config.validate(), std::move(config))), penalty_(config_.lambda) {}
  EwcRegulariser(const EwcRegulariser&) = delete;  // the learner's hook points at the penalty
  EwcRegulariser& operator=(const EwcRegulariser&) = delete;

  void begin_stage(const StageContext<T>& ctx) override {
    const std::size_t k = ctx.stage;
    const auto dir = state_dir(ctx);
    if (penalty_.tasks() < k && std::filesystem::exists(dir / "manifest.json")) penalty_.load(dir);
    penalty_.truncate(k);  // a stage interrupted after its Fisher was saved is being rerun
    if (penalty_.tasks() != k)
      throw std::runtime_error("Finetune+EWC: stage " + std::to_string(k) + " starts with penalties for " +
                               std::to_string(penalty_.tasks()) + " finished tasks (missing " + (dir / "manifest.json").string() + "?)");
    ctx.learner.set_actor_gradient_hook(penalty_.gradient_hook(config_.group));
  }

  void end_training(const StageContext<T>& ctx, OnlineTrainer<T>& trainer) override {
    ActorCritic<T>& m = ctx.learner.model();
    const int g = m.store.require_group(config_.group);
    VectorX<T> fisher = fisher_diagonal(m.encoder, m.policy, m.store, g, {&trainer.online(), &trainer.demo()}, config_.fisher,
                                        derive_seed(ctx.seed, seed_streams::ewc_fisher, ctx.stage));
    penalty_.add_task(std::move(fisher), m.store.values(g));
    penalty_.save(state_dir(ctx));
  }

  const EwcConfig& config() const { return config_; }
  const EwcPenalty<T>& penalty() const { return penalty_; }

 private:
  static std::filesystem::path state_dir(const StageContext<T>& ctx) { return ctx.run_dir / "ewc"; }

  EwcConfig config_;
  EwcPenalty<T> penalty_;
};

}  // namespace cider

#pragma once
// CIDER's retention objective. At the start of stage k the current policy, about to become the
// student, is frozen as the teacher: its outputs on every archived state of tasks < k are cached
// (TeacherCache under <run_dir>/teacher_cache, keyed by the teacher's parameter hash, so that a
// resumed stage reuses them). Each update draws a batch of archived states with a TaskSampler
// (balanced over tasks, or in proportion to their sizes) and compares the student's outputs with
// the teacher's: by the configured DistillLoss (reverse KL in the paper), or by a loss of the
// caller's, a function of the DistillationBatch (the extension point for a new retention loss).
// TeacherDistillationConfig holds the stream's settings: how many updates follow each learner
// step, the batch, the loss, the sampling, the stream's Adam and whose outputs the targets are.
// With `targets_at_hand_over`, each task's targets are the outputs of the policy handed over at the
// end of that task's stage, kept for every later stage (the cache grows by one task per stage),
// so that one stage's drift is not the next stage's target.

#include "cider/continual/continual_method.hpp"
#include "cider/continual/distillation_step.hpp"
#include "cider/core/config_fields.hpp"
#include "cider/detail/seed.hpp"

#include <functional>
#include <memory>
#include <stdexcept>

namespace cider {

struct TeacherDistillationConfig {
  double ratio = 1.0;  // u_ID / u_RL: updates per learner step
  int batch = 256;
  DistillLoss loss = DistillLoss::ReverseKL;
  TaskSampling sampling = TaskSampling::Balanced;
  AdamConfig adam{3e-4, 0.9, 0.999, 1e-8};
  bool targets_at_hand_over = false;  // false: the paper's teacher, the policy at the start of the current stage

  static constexpr Range kRatio = Range::closed(0, 1000);

  // The JSON names are those of the drivers' configs (and of every kept report's "config").
  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.value("loss", c.loss);
    v.value("sampling", c.sampling);
    v.number("distill_ratio", c.ratio, kRatio);
    v.number("distill_batch", c.batch, Range::closed(1, kMaxBatch));
    v.number("distill_lr", c.adam.lr, AdamConfig::kLr);
    v.omit_if("distill_targets_at_hand_over", c.targets_at_hand_over, false);
  }
  void validate(const std::string& where = "TeacherDistillationConfig") const {
    check_config(*this, where);
    adam.validate(where + ".adam");
  }
};

template <class T>
class TeacherDistillation : public RetentionObjective<T> {
 public:
  // The loss of one batch (1x1); empty: the config's DistillLoss.
  using Loss = std::function<Var<T>(const DistillationBatch<T>&)>;

  explicit TeacherDistillation(TeacherDistillationConfig config = {}, Loss loss = {})
      : config_((config.validate(), config)), loss_(std::move(loss)) {}

  void begin_stage(const StageContext<T>& ctx) override {
    const ActorCritic<T>& m = ctx.learner.model();
    const std::uint64_t hash = parameter_hash(m.store, {groups::encoder, groups::actor});
    const auto cache_dir = ctx.run_dir / "teacher_cache";
    const std::vector<Archive>& archives = ctx.archives.archives();
    if (!cache_.load(cache_dir, hash, archives)) {
      if (config_.targets_at_hand_over && archives.size() > 1) {
        // The previous stage's cache holds the earlier tasks' targets; the current policy is the
        // one handed over by the task just archived.
        const std::vector<Archive> earlier(archives.begin(), archives.end() - 1);
        if (!cache_.load_any_teacher(cache_dir, earlier))
          throw std::runtime_error(cache_dir.string() + ": the previous stage's teacher cache is missing or does not match the archives; " +
                                   "the targets of the tasks before '" + archives.back().task + "' cannot be rebuilt");
        cache_.append(m.encoder, m.policy, m.store, archives.back(), hash);
      } else {
        cache_.build(m.encoder, m.policy, m.store, archives, hash);
      }
      cache_.save(cache_dir);
    }
    std::vector<long long> sizes;
    for (const Archive& a : ctx.archives.archives()) sizes.push_back(a.transitions.size());
    sampler_ = std::make_unique<TaskSampler>(sizes, config_.sampling,
                                             derive_seed(ctx.seed, seed_streams::distillation_sampler, ctx.archives.size()));
    archives_ = &ctx.archives;
  }

  double updates_per_learner_step() const override { return config_.ratio; }
  AdamConfig adam() const override { return config_.adam; }

  Var<T> loss(Tape<T>& tape, ActorCritic<T>& student) override {
    if (!sampler_) throw std::logic_error("TeacherDistillation::loss before begin_stage");
    return step_.batch_loss(tape, student, *sampler_, archives_->archives(), cache_.tasks(), config_.batch,
                            [this](const DistillationBatch<T>& b) { return loss_ ? loss_(b) : distill_loss(config_.loss, b); });
  }

  // Mean KL(policy || teacher) on each earlier task's archive.
  std::vector<double> drift(const StageContext<T>& ctx) override {
    const ActorCritic<T>& m = ctx.learner.model();
    return cache_.drift(m.encoder, m.policy, m.store, ctx.archives.archives());
  }

  const TeacherDistillationConfig& config() const { return config_; }
  const TeacherCache<T>& teacher_cache() const { return cache_; }

 private:
  TeacherDistillationConfig config_;
  Loss loss_;
  TeacherCache<T> cache_;
  std::unique_ptr<TaskSampler> sampler_;
  const ArchiveStore* archives_ = nullptr;
  DistillationStep<T> step_;
};

}  // namespace cider

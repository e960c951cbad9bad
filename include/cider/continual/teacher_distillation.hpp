#pragma once
// CIDER's retention objective. At the start of stage k the current policy, about to become the
// student, is frozen as the teacher: its outputs on every archived state of tasks < k are cached
// (TeacherCache under <run_dir>/teacher_cache, keyed by the teacher's parameter hash, so that a
// resumed stage reuses them). Each update draws a batch of archived states with a TaskSampler
// (balanced over tasks, or in proportion to their sizes) and compares the student's outputs with
// the teacher's: by the configured DistillLoss (reverse KL in the paper), or by a loss of the
// caller's, a function of the DistillationBatch (the extension point for a new retention loss).
// TeacherDistillationConfig holds the stream's settings: how many updates follow each learner
// step, the batch, the loss, the sampling and the stream's Adam.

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

  static constexpr Range kRatio = Range::closed(0, 1000);

  // The JSON names are those of the drivers' configs (and of every kept report's "config").
  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.value("loss", c.loss);
    v.value("sampling", c.sampling);
    v.number("distill_ratio", c.ratio, kRatio);
    v.number("distill_batch", c.batch, Range::closed(1, kMaxBatch));
    v.number("distill_lr", c.adam.lr, AdamConfig::kLr);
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
    if (!cache_.load(cache_dir, hash, ctx.archives.archives())) {
      cache_.build(m.encoder, m.policy, m.store, ctx.archives.archives(), hash);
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

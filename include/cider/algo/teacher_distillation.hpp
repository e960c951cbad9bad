#pragma once
// CIDER's retention objective. At the start of stage k the current policy, about to become the
// student, is frozen as the teacher: its outputs on every archived state of tasks < k are cached
// (TeacherCache under <run_dir>/teacher_cache, keyed by the teacher's parameter hash, so that a
// resumed stage reuses them). Each update draws a batch of archived states with a TaskSampler
// (balanced over tasks, or in proportion to their sizes) and compares the student's outputs with
// the teacher's. batch_loss() is the extension point for a new retention loss; the default is the
// configured DistillLoss (reverse KL in the paper). With `targets_at_hand_over`, each task's
// targets are instead the outputs of the policy handed over at the end of that task's stage, kept
// for every later stage (the cache grows by one task per stage), so that one stage's drift is not
// the next stage's target.

#include "cider/algo/continual_method.hpp"
#include "cider/algo/distillation_step.hpp"
#include "cider/detail/seed.hpp"

#include <memory>
#include <stdexcept>

namespace cider {

template <class T>
class TeacherDistillation : public RetentionObjective<T> {
 public:
  explicit TeacherDistillation(DistillLoss loss = DistillLoss::ReverseKL, TaskSampling sampling = TaskSampling::Balanced, int batch = 256,
                               bool targets_at_hand_over = false)
      : loss_(loss), sampling_(sampling), batch_(batch), targets_at_hand_over_(targets_at_hand_over) {
    if (batch < 1) throw std::invalid_argument("TeacherDistillation: batch must be positive, got " + std::to_string(batch));
  }

  void begin_stage(const StageContext<T>& ctx) override {
    const ActorCritic<T>& m = ctx.learner.model();
    const std::uint64_t hash = parameter_hash(m.store, {groups::encoder, groups::actor});
    const auto cache_dir = ctx.run_dir / "teacher_cache";
    const std::vector<Archive>& archives = ctx.archives.archives();
    if (!cache_.load(cache_dir, hash, archives)) {
      if (targets_at_hand_over_ && archives.size() > 1) {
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
    sampler_ = std::make_unique<TaskSampler>(sizes, sampling_, derive_seed(ctx.seed, seed_streams::distillation_sampler, ctx.archives.size()));
    archives_ = &ctx.archives;
  }

  Var<T> loss(Tape<T>& tape, ActorCritic<T>& student) override {
    if (!sampler_) throw std::logic_error("TeacherDistillation::loss before begin_stage");
    return step_.batch_loss(tape, student, *sampler_, archives_->archives(), cache_.tasks(), batch_,
                            [this](const GaussianParams<T>& s, Var<T> mean, Var<T> log_std, const std::vector<int>& task) {
                              return batch_loss(s, mean, log_std, task);
                            });
  }

  // Mean KL(policy || teacher) on each earlier task's archive.
  std::vector<double> drift(const StageContext<T>& ctx) override {
    const ActorCritic<T>& m = ctx.learner.model();
    return cache_.drift(m.encoder, m.policy, m.store, ctx.archives.archives());
  }

  const TeacherCache<T>& teacher_cache() const { return cache_; }

 protected:
  // The loss on one batch (1x1): the student's pre-tanh Gaussian on the drawn states, the
  // teacher's cached mean and log std on them (action_dim x batch), and each column's task.
  virtual Var<T> batch_loss(const GaussianParams<T>& student, Var<T> teacher_mean, Var<T> teacher_log_std, const std::vector<int>& task) {
    (void)task;
    return distill_loss(loss_, student, teacher_mean, teacher_log_std);
  }

 private:
  DistillLoss loss_;
  TaskSampling sampling_;
  Eigen::Index batch_;
  bool targets_at_hand_over_;
  TeacherCache<T> cache_;
  std::unique_ptr<TaskSampler> sampler_;
  const ArchiveStore* archives_ = nullptr;
  DistillationStep<T> step_;
};

}  // namespace cider

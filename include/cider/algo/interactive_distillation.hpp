#pragma once
// Interactive Distillation (Algorithm 1 of the paper) and the Finetune family, over a sequence of
// tasks. Stage k:
//   1. if k > 0: the current policy is the frozen teacher; its outputs on every archived state of
//      tasks < k are cached (TeacherCache, keyed by the teacher's parameter hash);
//   2. the policy continues from the previous stage (or restarts from scratch at `scratch_stage`);
//   3. a fresh replay buffer; online RLPD with the operator; after every learner step,
//      `distill_ratio` distillation updates on task-balanced batches of cached teacher outputs
//      (a ratio of 0.5 makes one update every other step), on the distillation stream's own tape
//      and Adam, routed by the config's router;
//   4. the stage ends on the success criterion or the step budget; the task is archived and every
//      seen task is evaluated (S[i][k] from eval_sets x eval_episodes deterministic episodes).
// With distill = false this is Finetune; with replay_old = true old tasks' transitions are mixed
// into the replay buffer (Finetune+Replay). After each stage the learner, the archives and the
// progress are saved under run_dir; run() resumes after the last completed stage.

#include "cider/algo/config_json.hpp"
#include "cider/algo/distillation_step.hpp"
#include "cider/algo/online_trainer.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/data/teacher_cache.hpp"
#include "cider/losses/distill.hpp"

#include <filesystem>
#include <functional>
#include <iomanip>
#include <memory>
#include <sstream>

namespace cider {

struct ContinualConfig {
  RlpdConfig rlpd;
  TrainerConfig trainer;
  ArchiveConfig archive;
  bool distill = true;
  bool replay_old = false;
  DistillLoss loss = DistillLoss::ReverseKL;
  TaskSampling sampling = TaskSampling::Balanced;
  double distill_ratio = 1.0;  // u_ID / u_RL
  int distill_batch = 256;
  AdamConfig distill_adam{3e-4, 0.9, 0.999, 1e-8};
  int scratch_stage = -1;      // stage (0-based) whose policy starts from scratch; -1: always continue
  bool scratch_every_stage = false;  // independent single-task learners (experts from scratch)
  int eval_sets = 5;
  int eval_episodes = 20;      // per set

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    using detail::Range;
    v.section("rlpd", c.rlpd);
    v.section("trainer", c.trainer);
    v.section("archive", c.archive);
    v.value("distill", c.distill);
    v.value("replay_old", c.replay_old);
    v.value("loss", c.loss);
    v.value("sampling", c.sampling);
    v.number("distill_ratio", c.distill_ratio, Range::closed(0, 1000));
    v.number("distill_batch", c.distill_batch, Range::closed(1, detail::kMaxBatch));
    v.number("distill_lr", c.distill_adam.lr, AdamConfig::kLr);
    v.number("scratch_stage", c.scratch_stage, Range::closed(-1, detail::kMaxEpisodes));
    v.value("scratch_every_stage", c.scratch_every_stage);
    v.number("eval_sets", c.eval_sets, Range::closed(1, 1000));
    v.number("eval_episodes", c.eval_episodes, Range::closed(1, detail::kMaxEpisodes));
  }
  void validate(const std::string& where = "ContinualConfig") const {
    detail::check_config(*this, where);
    distill_adam.validate(where + ".distill_adam");
  }
};

// One task of the sequence: its environment and operator (not owned).
struct ContinualTask {
  std::string name;
  Env* env;
  Operator* op;
};

template <class T>
class InteractiveDistillation;

// Extension points for methods built on the same loop (EWC computes its Fisher after a stage and
// installs a gradient hook before the next). Either may be empty.
template <class T>
struct StageHooks {
  std::function<void(InteractiveDistillation<T>&, std::size_t stage)> before_stage;  // after the learner is set up
  std::function<void(InteractiveDistillation<T>&, std::size_t stage, OnlineTrainer<T>&)> after_training;  // before archiving
};

struct StageResult {
  std::string task;
  TrainerState training;
  std::vector<std::vector<double>> eval_sets;  // [task i <= k][set]: success rates
  long long distill_updates = 0;
  double last_distill_loss = 0;
  std::vector<double> teacher_kl;  // [task i < k]: mean KL(policy || teacher) on archive i after training
  double wall_seconds = 0;
};

template <class T>
class InteractiveDistillation {
 public:
  InteractiveDistillation(std::vector<ContinualTask> tasks, ContinualConfig config, std::uint64_t seed, std::filesystem::path run_dir,
                          std::ostream* log = &std::cerr)
      : tasks_(std::move(tasks)),
        config_((config.validate(), std::move(config))),
        seed_(seed),
        run_dir_(std::move(run_dir)),
        log_(log),
        archives_(run_dir_ / "archives") {
    if (tasks_.empty()) throw std::invalid_argument("InteractiveDistillation: no tasks");
    for (const ContinualTask& t : tasks_) {
      if (!t.env) throw std::invalid_argument("InteractiveDistillation: task '" + t.name + "' has no environment");
      if (t.env->action_dim() != tasks_[0].env->action_dim() ||
          t.env->observation_spec().state_dim != tasks_[0].env->observation_spec().state_dim)
        throw std::invalid_argument("InteractiveDistillation: task '" + t.name + "' differs in action or observation size");
    }
    learner_ = make_learner(seed_);
  }

  // Runs (or resumes) every stage; returns one result per stage.
  const std::vector<StageResult>& run() {
    resume_if_possible();
    for (std::size_t k = results_.size(); k < tasks_.size(); ++k) run_stage(k);
    return results_;
  }

  // One distillation update on a balanced batch of cached teacher outputs; returns the loss.
  double distill_update() {
    return distill_step_.update(learner_->model(), *distill_adam_, distill_mask_, config_.loss, *sampler_, archives_.archives(),
                                cache_.tasks(), config_.distill_batch);
  }

  void set_hooks(StageHooks<T> hooks) { hooks_ = std::move(hooks); }

  Rlpd<T>& learner() { return *learner_; }
  const std::vector<StageResult>& results() const { return results_; }
  const ArchiveStore& archives() const { return archives_; }
  const TeacherCache<T>& teacher_cache() const { return cache_; }
  const ContinualConfig& config() const { return config_; }
  const std::vector<ContinualTask>& tasks() const { return tasks_; }

  // Deterministic success rates of the current policy on task i: one value per evaluation set.
  // The same episodes (seeds) at every stage, so columns of S are comparable.
  std::vector<double> evaluate_task(std::size_t i) {
    PolicyRunner<T> runner(learner_->model().encoder, learner_->model().policy, learner_->model().store);
    return evaluation_sets(
        *tasks_[i].env, [&](const Observation& o) { return Vector(runner.act(o, true).template cast<float>()); }, config_.eval_sets,
        config_.eval_episodes, seed_, i);
  }

 private:
  std::unique_ptr<Rlpd<T>> make_learner(std::uint64_t seed) const {
    const ContinualTask& t = tasks_[0];
    return std::make_unique<Rlpd<T>>(t.env->observation_spec(), t.env->action_dim(), config_.rlpd, seed);
  }

  void run_stage(std::size_t k) {
    const auto start = std::chrono::steady_clock::now();
    const ContinualTask& task = tasks_[k];
    if (log_) *log_ << "=== stage " << k + 1 << "/" << tasks_.size() << ": " << task.name << " ===\n";
    const bool distilling = config_.distill && k > 0;
    if (distilling) prepare_distillation();
    if (k > 0 && (int(k) == config_.scratch_stage || config_.scratch_every_stage))
      learner_ = make_learner(derive_seed(seed_, seed_streams::stage_initialisation, k));  // the policy restarts from a fresh initialisation
    if (distilling) {
      distill_mask_ = config_.rlpd.routing.mask(streams::distill, learner_->model().store);
      distill_adam_ = std::make_unique<Adam<T>>(learner_->model().store, distill_mask_, config_.distill_adam);
    }

    TrainerConfig tc = config_.trainer;
    tc.checkpoint_dir.clear();
    if (config_.replay_old)
      for (const Archive& a : archives_.archives()) tc.online_capacity += a.transitions.size();
    OnlineTrainer<T> trainer(*task.env, task.op, *learner_, tc, derive_seed(seed_, seed_streams::stage_trainer, k), log_);
    if (config_.replay_old)
      for (const Archive& a : archives_.archives())
        for (Eigen::Index i = 0; i < a.transitions.size(); ++i) append_transition(a.transitions, i, trainer.online());
    const Eigen::Index preloaded = trainer.online().size();

    StageResult result;
    result.task = task.name;
    double credit = 0, loss_sum = 0;
    long long loss_count = 0;  // distillation losses since the last progress line
    if (distilling) {
      trainer.set_after_learner_step([&] {
        credit += config_.distill_ratio;
        for (; credit >= 1; credit -= 1) {
          result.last_distill_loss = distill_update();
          ++result.distill_updates;
          loss_sum += result.last_distill_loss;
          ++loss_count;
        }
      });
      trainer.set_log_suffix([&] {
        if (loss_count == 0) return std::string();
        std::ostringstream s;
        s << std::setprecision(3) << " distill " << loss_sum / double(loss_count);
        loss_sum = 0;
        loss_count = 0;
        return s.str();
      });
    }
    if (hooks_.before_stage) hooks_.before_stage(*this, k);
    result.training = trainer.run();
    if (hooks_.after_training) hooks_.after_training(*this, k, trainer);
    if (distilling) {
      const ActorCritic<T>& m = learner_->model();
      result.teacher_kl = cache_.drift(m.encoder, m.policy, m.store, archives_.archives());
    }

    Archive archive = archive_stage(task.name, trainer, preloaded, result.training, k);
    archives_.add(std::move(archive));

    for (std::size_t i = 0; i <= k; ++i) result.eval_sets.push_back(evaluate_task(i));
    result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    results_.push_back(std::move(result));
    if (log_) log_stage(k);
    save_progress();
  }

  // The stage's archive: its own online transitions (with replay, the buffer starts with old
  // tasks' transitions, which are skipped) and its demonstrations.
  Archive archive_stage(const std::string& name, OnlineTrainer<T>& trainer, Eigen::Index preloaded, const TrainerState& s,
                        std::size_t k) {
    const ReplayBuffer& online = trainer.online();
    std::unique_ptr<ReplayBuffer> own;
    if (preloaded > 0) {
      own = std::make_unique<ReplayBuffer>(online.spec(), online.action_dim(), std::max<Eigen::Index>(1, online.size() - preloaded));
      for (Eigen::Index i = preloaded; i < online.size(); ++i) append_transition(online, i, *own);
    }
    const ReplayBuffer& mine = own ? *own : online;
    return make_archive(name, {ArchiveSource{&mine, mine.size()}, ArchiveSource{&trainer.demo(), Eigen::Index(s.demonstration_transitions)}},
                        config_.archive, derive_seed(seed_, seed_streams::stage_archive, k));
  }

  void prepare_distillation() {
    const ActorCritic<T>& m = learner_->model();
    const std::uint64_t hash = parameter_hash(m.store, {groups::encoder, groups::actor});
    const auto cache_dir = run_dir_ / "teacher_cache";
    if (!cache_.load(cache_dir, hash, archives_.archives())) {
      cache_.build(m.encoder, m.policy, m.store, archives_.archives(), hash);
      cache_.save(cache_dir);
    }
    std::vector<long long> sizes;
    for (const Archive& a : archives_.archives()) sizes.push_back(a.transitions.size());
    sampler_ = std::make_unique<TaskSampler>(sizes, config_.sampling, derive_seed(seed_, seed_streams::distillation_sampler, archives_.size()));
  }

  void log_stage(std::size_t k) const {
    const StageResult& r = results_[k];
    *log_ << "stage " << k + 1 << " (" << r.task << "): " << r.training.env_steps << " env steps, solved "
          << (r.training.solved ? "yes" : "no") << ", " << r.distill_updates << " distillation updates, " << r.wall_seconds
          << " s; success on seen tasks:";
    for (std::size_t i = 0; i < r.eval_sets.size(); ++i) {
      double m = 0;
      for (double v : r.eval_sets[i]) m += v;
      *log_ << " " << tasks_[i].name << "=" << m / double(r.eval_sets[i].size());
    }
    if (!r.teacher_kl.empty()) {
      *log_ << "; KL(policy || teacher) on earlier tasks' archives:";
      for (std::size_t i = 0; i < r.teacher_kl.size(); ++i) *log_ << " " << tasks_[i].name << "=" << r.teacher_kl[i];
    }
    *log_ << "\n";
  }

  json progress_json() const {
    json stages = json::array();
    for (const StageResult& r : results_)
      stages.push_back({{"task", r.task},
                        {"training", to_json(r.training)},
                        {"eval_sets", r.eval_sets},
                        {"distill_updates", r.distill_updates},
                        {"last_distill_loss", r.last_distill_loss},
                        {"teacher_kl", r.teacher_kl},
                        {"wall_seconds", r.wall_seconds}});
    return {{"stages", stages}, {"seed", seed_}};
  }

  void save_progress() const {
    CheckpointWriter w(run_dir_ / "learner");
    learner_->save(w);
    w.meta()["progress"] = progress_json();
    w.commit();
  }

  void resume_if_possible() {
    if (!results_.empty() || !std::filesystem::exists(run_dir_ / "learner" / "manifest.json")) return;
    const CheckpointReader r(run_dir_ / "learner");
    const json& progress = json_member(r.meta(), "progress", "learner checkpoint meta");
    if (json_get<std::uint64_t>(progress, "seed", "progress") != seed_)
      throw std::runtime_error("run directory " + run_dir_.string() + " belongs to a run with another seed");
    std::vector<StageResult> results;
    for (const json& s : json_member(progress, "stages", "progress")) {
      StageResult res;
      res.task = json_get<std::string>(s, "task", "progress.stages");
      res.training = trainer_state_from_json(json_member(s, "training", "progress.stages"), "progress.stages.training");
      res.eval_sets = json_get<std::vector<std::vector<double>>>(s, "eval_sets", "progress.stages");
      res.distill_updates = json_get<long long>(s, "distill_updates", "progress.stages");
      res.last_distill_loss = json_get<double>(s, "last_distill_loss", "progress.stages");
      if (s.contains("teacher_kl")) res.teacher_kl = json_get<std::vector<double>>(s, "teacher_kl", "progress.stages");
      res.wall_seconds = json_get<double>(s, "wall_seconds", "progress.stages");
      results.push_back(std::move(res));
    }
    // A stage saves its archive before its progress: an interrupted stage may have left its
    // archive, which its re-run replaces, so only the completed stages' archives are loaded.
    archives_.load(results.size());
    if (archives_.size() != results.size())
      throw std::runtime_error("run directory " + run_dir_.string() + ": " + std::to_string(archives_.size()) + " archives for " +
                               std::to_string(results.size()) + " completed stages");
    CheckpointRestore restore(r);
    learner_->stage_restore(r, restore);
    restore.commit();
    results_ = std::move(results);
    if (log_) *log_ << "resumed " << run_dir_.string() << " after stage " << results_.size() << "\n";
  }

  std::vector<ContinualTask> tasks_;
  ContinualConfig config_;
  std::uint64_t seed_;
  std::filesystem::path run_dir_;
  std::ostream* log_;
  ArchiveStore archives_;
  std::unique_ptr<Rlpd<T>> learner_;
  TeacherCache<T> cache_;
  std::unique_ptr<TaskSampler> sampler_;
  GroupMask distill_mask_;
  std::unique_ptr<Adam<T>> distill_adam_;
  DistillationStep<T> distill_step_;
  std::vector<StageResult> results_;
  StageHooks<T> hooks_;
};

}  // namespace cider

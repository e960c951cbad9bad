#pragma once
// The continual stage loop: Interactive Distillation (Algorithm 1 of the paper) and the Finetune
// family, over a sequence of tasks, as compositions of the parts in continual_method.hpp. Stage k:
//   1. if k > 0, the retention objective begins the stage while the current policy is still the
//      previous stage's (CIDER: the frozen teacher's outputs on every archived state are cached);
//   2. the policy continues from the previous stage (or restarts from scratch at `scratch_stage`);
//   3. a fresh replay buffer (preloaded by the replay policy, if any); the regulariser begins the
//      stage; online RLPD with the operator; after every learner step, `distill_ratio` updates of
//      the retention objective (a ratio of 0.5 makes one update every other step), on the
//      distillation stream's own tape and Adam, routed by the config's router;
//   4. the stage ends on the success criterion or the step budget; the regulariser ends its
//      training, the task is archived and every seen task is evaluated (S[i][k] from eval_sets x
//      eval_episodes deterministic episodes).
// Without an explicit ContinualMethod the config chooses the parts: distill = true is CIDER
// (TeacherDistillation with the config's loss, sampling and batch), false Finetune; replay_old
// adds ArchiveReplay (Finetune+Replay). After each stage the learner, the archives and the
// progress are saved under run_dir; run() resumes after the last completed stage.

#include "cider/algo/archive_replay.hpp"
#include "cider/algo/config_json.hpp"
#include "cider/algo/continual_method.hpp"
#include "cider/algo/teacher_distillation.hpp"
#include "cider/eval/metrics.hpp"
#include "cider/eval/progress.hpp"

#include <filesystem>
#include <functional>
#include <memory>

namespace cider {

struct ContinualConfig {
  RlpdConfig rlpd;
  TrainerConfig trainer;
  ArchiveConfig archive;
  bool distill = true;
  bool replay_old = false;
  bool replay_to_actor = true;  // with replay_old: the actor's RL loss sees the replayed transitions too
  DistillLoss loss = DistillLoss::ReverseKL;
  TaskSampling sampling = TaskSampling::Balanced;
  double distill_ratio = 1.0;  // u_ID / u_RL
  int distill_batch = 256;
  bool distill_targets_at_hand_over = false;  // see TeacherDistillation (false: the paper's teacher, the previous stage's policy)
  AdamConfig distill_adam{3e-4, 0.9, 0.999, 1e-8};
  int scratch_stage = -1;      // stage (0-based) whose policy starts from scratch; -1: always continue
  bool scratch_every_stage = false;  // independent single-task learners (experts from scratch)
  int eval_sets = 5;
  int eval_episodes = 20;      // per set

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.section("rlpd", c.rlpd);
    v.section("trainer", c.trainer);
    v.section("archive", c.archive);
    v.value("distill", c.distill);
    v.value("replay_old", c.replay_old);
    v.value("replay_to_actor", c.replay_to_actor);
    v.value("loss", c.loss);
    v.value("sampling", c.sampling);
    v.number("distill_ratio", c.distill_ratio, Range::closed(0, 1000));
    v.number("distill_batch", c.distill_batch, Range::closed(1, kMaxBatch));
    v.number("distill_lr", c.distill_adam.lr, AdamConfig::kLr);
    v.omit_if("distill_targets_at_hand_over", c.distill_targets_at_hand_over, false);
    v.number("scratch_stage", c.scratch_stage, Range::closed(-1, kMaxEpisodes));
    v.value("scratch_every_stage", c.scratch_every_stage);
    v.number("eval_sets", c.eval_sets, Range::closed(1, 1000));
    v.number("eval_episodes", c.eval_episodes, Range::closed(1, kMaxEpisodes));
  }
  void validate(const std::string& where = "ContinualConfig") const {
    check_config(*this, where);
    distill_adam.validate(where + ".distill_adam");
  }
};

template <class T>
class InteractiveDistillation;

// Observers of the loop (e.g. the experts run's policy snapshots), called where the regulariser
// is. Either may be empty.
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
  // The parts chosen by the config (see the header comment).
  InteractiveDistillation(std::vector<ContinualTask> tasks, ContinualConfig config, std::uint64_t seed, std::filesystem::path run_dir,
                          ProgressSink* progress = nullptr)
      : InteractiveDistillation(std::move(tasks), method_from_config((config.validate(), config)), config, seed, std::move(run_dir), progress) {}

  // An explicit composition; config.distill and config.replay_old are not consulted.
  InteractiveDistillation(std::vector<ContinualTask> tasks, ContinualMethod<T> method, ContinualConfig config, std::uint64_t seed,
                          std::filesystem::path run_dir, ProgressSink* progress = nullptr)
      : tasks_(std::move(tasks)),
        method_(std::move(method)),
        config_((config.validate(), std::move(config))),
        seed_(seed),
        run_dir_(std::move(run_dir)),
        progress_(progress),
        archives_(run_dir_ / "archives") {
    if (tasks_.empty()) throw std::invalid_argument("InteractiveDistillation: no tasks");
    for (const ContinualTask& t : tasks_) {
      if (!t.env) throw std::invalid_argument("InteractiveDistillation: task '" + t.name + "' has no environment");
      if (t.env->action_dim() != tasks_[0].env->action_dim() ||
          t.env->observation_spec().state_dim != tasks_[0].env->observation_spec().state_dim)
        throw std::invalid_argument("InteractiveDistillation: task '" + t.name + "' differs in action or observation size");
      const long long most = (long long)config_.archive.policy_episodes * t.env->max_episode_steps();
      if (config_.archive.capacity > 0 && most > config_.archive.capacity)
        throw std::invalid_argument("InteractiveDistillation: archive.policy_episodes = " + std::to_string(config_.archive.policy_episodes) +
                                    " episodes of up to " + std::to_string(t.env->max_episode_steps()) + " steps of task '" + t.name +
                                    "' may not fit in archive.capacity = " + std::to_string(config_.archive.capacity));
    }
    learner_ = make_learner(seed_);
  }

  // Runs (or resumes) every stage; returns one result per stage.
  const std::vector<StageResult>& run() {
    resume_if_possible();
    if (progress_) progress_->run_started(results_.size());
    for (std::size_t k = results_.size(); k < tasks_.size(); ++k) run_stage(k);
    return results_;
  }

  // One update of the retention objective (during a stage k > 0); returns its loss.
  double distill_update() {
    if (!method_.retention || !distill_adam_) throw std::logic_error("InteractiveDistillation::distill_update outside a retention stage");
    distill_tape_.set_pool(learner_->pool());
    distill_tape_.reset(distill_mask_);
    const Var<T> l = method_.retention->loss(distill_tape_, learner_->model());
    distill_tape_.backward(l);
    distill_adam_->step(learner_->model().store);
    return double(l.value()(0, 0));
  }

  static ContinualMethod<T> method_from_config(const ContinualConfig& c) {
    ContinualMethod<T> m;
    if (c.distill) m.retention = std::make_shared<TeacherDistillation<T>>(c.loss, c.sampling, c.distill_batch, c.distill_targets_at_hand_over);
    if (c.replay_old) m.replay = std::make_shared<ArchiveReplay>(c.replay_to_actor);
    return m;
  }

  void set_hooks(StageHooks<T> hooks) { hooks_ = std::move(hooks); }

  // Where each stage's online episodes come from: a factory called after the stage's trainer is
  // set up (its buffers preloaded); the source lives until the stage ends. Empty (the default):
  // the trainer runs them in the task's env. E.g. actor processes (fleet/fleet_episodes.hpp).
  using EpisodeSourceFactory = std::function<std::unique_ptr<EpisodeSource<T>>(std::size_t stage, OnlineTrainer<T>& trainer)>;
  void set_episode_sources(EpisodeSourceFactory factory) { episode_sources_ = std::move(factory); }

  Rlpd<T>& learner() { return *learner_; }
  const std::vector<StageResult>& results() const { return results_; }
  const ArchiveStore& archives() const { return archives_; }
  const ContinualMethod<T>& method() const { return method_; }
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
    if (progress_) progress_->note("", "=== stage " + std::to_string(k + 1) + "/" + std::to_string(tasks_.size()) + ": " + task.name + " ===");
    const bool distilling = method_.retention && k > 0;
    if (distilling) method_.retention->begin_stage(context(k));
    if (k > 0 && (int(k) == config_.scratch_stage || config_.scratch_every_stage))
      learner_ = make_learner(derive_seed(seed_, seed_streams::stage_initialisation, k));  // the policy restarts from a fresh initialisation
    if (distilling) {
      distill_mask_ = config_.rlpd.routing.mask(streams::distill, learner_->model().store);
      distill_adam_ = std::make_unique<Adam<T>>(learner_->model().store, distill_mask_, config_.distill_adam);
    }

    TrainerConfig tc = config_.trainer;
    tc.checkpoint_dir.clear();
    if (method_.replay) tc.online_capacity += method_.replay->preload_size(archives_);
    OnlineTrainer<T> trainer(*task.env, task.op, *learner_, tc, derive_seed(seed_, seed_streams::stage_trainer, k), progress_);
    if (method_.replay) method_.replay->preload(archives_, trainer.online());
    const Eigen::Index preloaded = trainer.online().size();
    if (method_.replay && !method_.replay->actor_sees_preloaded()) trainer.set_actor_online_begin(preloaded);
    const std::unique_ptr<EpisodeSource<T>> source = episode_sources_ ? episode_sources_(k, trainer) : nullptr;
    trainer.set_episode_source(source.get());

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
      trainer.set_extra_metrics([&](std::vector<ProgressMetric>& metrics) {
        if (loss_count == 0) return;
        metrics.push_back({"distill", loss_sum / double(loss_count)});
        loss_sum = 0;
        loss_count = 0;
      });
    }
    if (method_.regulariser) method_.regulariser->begin_stage(context(k));
    if (hooks_.before_stage) hooks_.before_stage(*this, k);
    result.training = trainer.run();
    if (method_.regulariser) method_.regulariser->end_training(context(k), trainer);
    if (hooks_.after_training) hooks_.after_training(*this, k, trainer);
    if (distilling) {
      result.teacher_kl = method_.retention->drift(context(k));
      distill_adam_.reset();
    }

    Archive archive = archive_stage(task.name, trainer, preloaded, result.training, k);
    archives_.add(std::move(archive));

    for (std::size_t i = 0; i <= k; ++i) result.eval_sets.push_back(evaluate_task(i));
    result.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    results_.push_back(std::move(result));
    if (progress_) {
      log_stage(k);
      progress_->stage(stage_progress(k));
    }
    save_progress();
  }

  // The stage's archive: its own online transitions (with replay, the buffer starts with old
  // tasks' transitions, which are skipped) and its demonstrations, and the handed-over policy's
  // episodes kept whole (ArchiveConfig::policy_episodes).
  Archive archive_stage(const std::string& name, OnlineTrainer<T>& trainer, Eigen::Index preloaded, const TrainerState& s,
                        std::size_t k) {
    const ReplayBuffer& online = trainer.online();
    std::unique_ptr<ReplayBuffer> own;
    if (preloaded > 0) {
      own = std::make_unique<ReplayBuffer>(online.spec(), online.action_dim(), std::max<Eigen::Index>(1, online.size() - preloaded));
      for (Eigen::Index i = preloaded; i < online.size(); ++i) append_transition(online, i, *own);
    }
    const ReplayBuffer& mine = own ? *own : online;
    std::vector<ArchiveSource> sources{{&mine, mine.size()}, {&trainer.demo(), Eigen::Index(s.demonstration_transitions)}};
    const ReplayBuffer episodes = policy_episodes(k);
    if (episodes.size() > 0) sources.push_back({&episodes, episodes.size(), true});
    return make_archive(name, sources, config_.archive, derive_seed(seed_, seed_streams::stage_archive, k));
  }

  ReplayBuffer policy_episodes(std::size_t k) {
    Env& env = *tasks_[k].env;
    const int episodes = config_.archive.policy_episodes;
    ReplayBuffer out(env.observation_spec(), env.action_dim(), std::max<Eigen::Index>(1, Eigen::Index(episodes) * env.max_episode_steps()));
    if (episodes == 0) return out;
    PolicyRunner<T> runner(learner_->model().encoder, learner_->model().policy, learner_->model().store);
    evaluate(
        env, [&](const Observation& o) { return Vector(runner.act(o, true).template cast<float>()); }, episodes,
        derive_seed(seed_, seed_streams::stage_policy_episodes, k),
        [&](const Observation& o, const Vector&, const StepResult& r) { out.add(o, r.action, r.reward, r.observation, r.terminated, r.truncated, false); });
    return out;
  }

  StageContext<T> context(std::size_t k) { return {k, tasks_, *learner_, archives_, run_dir_, seed_}; }

  void log_stage(std::size_t k) const {
    const StageResult& r = results_[k];
    std::string line = "stage " + std::to_string(k + 1) + " (" + r.task + "): " + std::to_string(r.training.env_steps) + " env steps, " +
                       std::to_string(r.training.learner_steps) + " learner steps, solved " +
                       (r.training.solved ? "yes" : "no") + ", " + std::to_string(r.distill_updates) + " distillation updates, " +
                       StreamProgress::format(r.wall_seconds) + " s; success on seen tasks:";
    for (std::size_t i = 0; i < r.eval_sets.size(); ++i) line += " " + tasks_[i].name + "=" + StreamProgress::format(mean_of(r.eval_sets[i]));
    if (!r.teacher_kl.empty()) {
      line += "; KL(policy || teacher) on earlier tasks' archives:";
      for (std::size_t i = 0; i < r.teacher_kl.size(); ++i) line += " " + tasks_[i].name + "=" + StreamProgress::format(r.teacher_kl[i]);
    }
    progress_->note("", line);
  }

  ProgressStage stage_progress(std::size_t k) const {
    const StageResult& r = results_[k];
    ProgressStage p = finished_stage(results_, k, tasks_);
    for (std::size_t i = 0; i < r.teacher_kl.size(); ++i) p.drift.push_back({tasks_[i].name, r.teacher_kl[i]});
    p.metrics = {{"env_steps", double(r.training.env_steps)},
                 {"learner_steps", double(r.training.learner_steps)},
                 {"episodes", double(r.training.episodes)},
                 {"interventions", double(r.training.interventions)},
                 {"solved", r.training.solved ? 1.0 : 0.0},
                 {"distill_updates", double(r.distill_updates)}};
    return p;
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
    if (progress_) progress_->note("", "resumed " + run_dir_.string() + " after stage " + std::to_string(results_.size()));
  }

  std::vector<ContinualTask> tasks_;
  ContinualMethod<T> method_;
  ContinualConfig config_;
  std::uint64_t seed_;
  std::filesystem::path run_dir_;
  ProgressSink* progress_;
  ArchiveStore archives_;
  std::unique_ptr<Rlpd<T>> learner_;
  GroupMask distill_mask_;
  std::unique_ptr<Adam<T>> distill_adam_;
  Tape<T> distill_tape_;
  std::vector<StageResult> results_;
  StageHooks<T> hooks_;
  EpisodeSourceFactory episode_sources_;
};

}  // namespace cider

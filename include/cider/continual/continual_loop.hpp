#pragma once
// The continual stage loop, one piece of code for every online method (CIDER, Finetune and its
// Replay and EWC variants, independent experts): Algorithm 1 of the paper with the method's parts
// (continual_method.hpp) called at fixed points. Stage k:
//   1. if k > 0, the retention objective begins the stage while the current policy is still the
//      previous stage's (CIDER: the frozen teacher's outputs on every archived state are cached);
//   2. the policy continues from the previous stage (or restarts from scratch at `scratch_stage`);
//   3. a fresh replay buffer (preloaded by the replay policy, if any); the regulariser begins the
//      stage; online RLPD with the operator; after every learner step, the retention objective's
//      updates_per_learner_step() updates (0.5 makes one update every other step), on the
//      retention stream's own tape and Adam (the objective's adam()), routed by the config's
//      router (its distill stream);
//   4. the stage ends on the success criterion or the step budget; the regulariser ends its
//      training, the task is archived and every seen task is evaluated (S[i][k] from eval_sets x
//      eval_episodes deterministic episodes).
// After each stage the learner, the archives and the progress are saved under run_dir; run()
// resumes after the last completed stage.

#include "cider/algo/config_json.hpp"
#include "cider/continual/continual_config.hpp"
#include "cider/continual/continual_method.hpp"
#include "cider/continual/stage_result.hpp"
#include "cider/eval/metrics.hpp"
#include "cider/eval/progress.hpp"

#include <filesystem>
#include <functional>
#include <memory>

namespace cider {

template <class T>
class ContinualLoop;

// Observers of the loop (e.g. the experts run's policy snapshots), called where the regulariser
// is. Either may be empty.
template <class T>
struct StageHooks {
  std::function<void(ContinualLoop<T>&, std::size_t stage)> before_stage;  // after the learner is set up
  std::function<void(ContinualLoop<T>&, std::size_t stage, OnlineTrainer<T>&)> after_training;  // before archiving
};

// Runs one method over a task sequence; the results and the saved progress are per stage.
template <class T>
class ContinualLoop {
 public:
  ContinualLoop(std::vector<ContinualTask> tasks, ContinualMethod<T> method, ContinualConfig config, std::uint64_t seed,
                std::filesystem::path run_dir, ProgressSink* progress = nullptr)
      : tasks_(std::move(tasks)),
        method_(std::move(method)),
        config_((config.validate(), std::move(config))),
        seed_(seed),
        run_dir_(std::move(run_dir)),
        progress_(progress),
        archives_(run_dir_ / "archives") {
    if (tasks_.empty()) throw std::invalid_argument("ContinualLoop: no tasks");
    for (const ContinualTask& t : tasks_) {
      if (!t.env) throw std::invalid_argument("ContinualLoop: task '" + t.name + "' has no environment");
      if (t.env->action_dim() != tasks_[0].env->action_dim() ||
          t.env->observation_spec().state_dim != tasks_[0].env->observation_spec().state_dim)
        throw std::invalid_argument("ContinualLoop: task '" + t.name + "' differs in action or observation size");
      const long long most = (long long)config_.archive.policy_episodes * t.env->max_episode_steps();
      if (config_.archive.capacity > 0 && most > config_.archive.capacity)
        throw std::invalid_argument("ContinualLoop: archive.policy_episodes = " + std::to_string(config_.archive.policy_episodes) +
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
  double retention_update() {
    if (!method_.retention || !retention_adam_) throw std::logic_error("ContinualLoop::retention_update outside a retention stage");
    retention_tape_.set_pool(learner_->pool());
    retention_tape_.reset(retention_mask_);
    const Var<T> l = method_.retention->loss(retention_tape_, learner_->model());
    retention_tape_.backward(l);
    retention_adam_->step(learner_->model().store);
    return double(l.value()(0, 0));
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
        *tasks_[i].env, [&](const Observation& o) { return runner.deterministic_action(o); }, config_.eval_sets,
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
    const bool retaining = method_.retention && k > 0;
    if (retaining) method_.retention->begin_stage(context(k));
    if (k > 0 && (int(k) == config_.scratch_stage || config_.scratch_every_stage))
      learner_ = make_learner(derive_seed(seed_, seed_streams::stage_initialisation, k));  // the policy restarts from a fresh initialisation
    if (retaining) {
      retention_mask_ = config_.rlpd.routing.mask(streams::distill, learner_->model().store);
      retention_adam_ = std::make_unique<Adam<T>>(learner_->model().store, retention_mask_, method_.retention->adam());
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
    long long loss_count = 0;  // retention losses since the last progress line
    if (retaining) {
      const double ratio = method_.retention->updates_per_learner_step();
      trainer.set_after_learner_step([&, ratio] {
        credit += ratio;
        for (; credit >= 1; credit -= 1) {
          result.last_retention_loss = retention_update();
          ++result.retention_updates;
          loss_sum += result.last_retention_loss;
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
    if (retaining) {
      result.drift = method_.retention->drift(context(k));
      retention_adam_.reset();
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
        env, [&](const Observation& o) { return runner.deterministic_action(o); }, episodes,
        derive_seed(seed_, seed_streams::stage_policy_episodes, k),
        [&](const Observation& o, const Vector&, const StepResult& r) { out.add(o, r.action, r.reward, r.observation, r.terminated, r.truncated, false); });
    return out;
  }

  StageContext<T> context(std::size_t k) { return {k, tasks_, *learner_, archives_, run_dir_, seed_}; }

  void log_stage(std::size_t k) const {
    const StageResult& r = results_[k];
    std::string line = "stage " + std::to_string(k + 1) + " (" + r.task + "): " + std::to_string(r.training.env_steps) + " env steps, " +
                       std::to_string(r.training.learner_steps) + " learner steps, solved " +
                       (r.training.solved ? "yes" : "no") + ", " + std::to_string(r.retention_updates) + " distillation updates, " +
                       StreamProgress::format(r.wall_seconds) + " s; success on seen tasks:";
    for (std::size_t i = 0; i < r.eval_sets.size(); ++i) line += " " + tasks_[i].name + "=" + StreamProgress::format(mean_of(r.eval_sets[i]));
    if (!r.drift.empty()) {
      line += "; KL(policy || teacher) on earlier tasks' archives:";
      for (std::size_t i = 0; i < r.drift.size(); ++i) line += " " + tasks_[i].name + "=" + StreamProgress::format(r.drift[i]);
    }
    progress_->note("", line);
  }

  ProgressStage stage_progress(std::size_t k) const {
    const StageResult& r = results_[k];
    ProgressStage p = finished_stage(results_, k, tasks_);
    for (std::size_t i = 0; i < r.drift.size(); ++i) p.drift.push_back({tasks_[i].name, r.drift[i]});
    p.metrics = {{"env_steps", double(r.training.env_steps)},
                 {"learner_steps", double(r.training.learner_steps)},
                 {"episodes", double(r.training.episodes)},
                 {"interventions", double(r.training.interventions)},
                 {"solved", r.training.solved ? 1.0 : 0.0},
                 {"distill_updates", double(r.retention_updates)}};
    return p;
  }

  json progress_json() const { return {{"stages", config_value_to_json(results_)}, {"seed", seed_}}; }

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
    config_value_from_json(json_member(progress, "stages", "progress"), results, "progress.stages");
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
  GroupMask retention_mask_;
  std::unique_ptr<Adam<T>> retention_adam_;
  Tape<T> retention_tape_;
  std::vector<StageResult> results_;
  StageHooks<T> hooks_;
  EpisodeSourceFactory episode_sources_;
};

}  // namespace cider

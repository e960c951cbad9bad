#pragma once
// Sequential offline baselines over recorded per-task datasets (the paper's baseline appendix).
//
// Every method trains on datasets[k] (an Archive holding the HIL-RL transitions of task k, e.g.
// from a run of independent single-task experts with unbounded archives) in stage k, without any
// environment interaction, then evaluates the deployable policy (encoder + actor) on tasks 0..k
// with evaluation_sets() and the run seed, so S[i][k] is measured on the same episodes as an
// ContinualLoop run with the same seed and eval_sets / eval_episodes.
//   SequentialBC         NLL of the task's intervention/demonstration transitions (intervened
//                        flag set), initialised from the previous stage's policy.
//   SequentialOfflineRL  TD3+BC (baselines/td3bc.hpp) or offline SAC (the Rlpd learner's step with
//                        both halves of every batch drawn from the task's dataset), initialised
//                        from the previous stage's networks (actor, critics and targets).
//   DisCoRL              given per-task expert policies, after stage k one offline task-balanced
//                        distillation of experts 0..k into a single student (a fresh student
//                        each time unless warm_start).
// A gradient step is one minibatch: for the RL variants one critic update (the actor is updated
// every second one: TD3's policy delay, RLPD's critic-actor ratio 2). Optimiser states carry over
// between stages (except DisCoRL's fresh students). Step counts are fixed budgets: there is no
// convergence test. Offline runs are not checkpointed; with OfflineRunConfig::policy_dir set, the
// deployable policy after stage k is saved to stage_snapshot_dir(policy_dir, k). The log gets a
// progress line per point of the loss curve (every loss_log_interval steps) and a summary line
// per stage.
// expert_run.hpp loads the datasets and experts an experts run saved; offline_report.hpp makes
// the RunReport.

#include "cider/continual/distillation_step.hpp"
#include "cider/continual/continual_loop.hpp"
#include "cider/algo/policy_snapshot.hpp"
#include "cider/losses/bc.hpp"
#include "cider/baselines/td3bc.hpp"

#include <chrono>
#include <cstdio>
#include <map>

namespace cider {

struct OfflineRunConfig {
  int eval_sets = 5;
  int eval_episodes = 20;           // per set
  long long loss_log_interval = 1000;  // gradient steps per point of the loss curve (0: none)
  std::filesystem::path policy_dir;    // when set, each stage's policy is saved to <policy_dir>/<kk>

  void validate() const {
    if (eval_sets <= 0 || eval_episodes <= 0) throw std::invalid_argument("OfflineRunConfig: eval_sets and eval_episodes must be positive");
    if (loss_log_interval < 0) throw std::invalid_argument("OfflineRunConfig: loss_log_interval must be non-negative");
  }
};

struct OfflineStageResult {
  std::string task;
  std::vector<std::vector<double>> eval_sets;             // [task i <= k][set]: success rates
  long long gradient_steps = 0;
  long long training_transitions = 0;                     // size of the data the stage trained on
  std::vector<std::pair<long long, double>> loss_curve;   // (steps so far, mean loss over the interval)
  double last_loss = 0;
  std::map<std::string, double> metrics;                  // method-specific (DisCoRL: "kl/<task>")
  double wall_seconds = 0;
};

// The stage loop shared by the offline methods: train on datasets[k], then evaluate tasks 0..k.
// Holds references: the environments and datasets must outlive it (temporaries are refused).
template <class T>
class OfflineSequence {
 public:
  virtual ~OfflineSequence() = default;

  // Runs every remaining stage; returns one result per stage.
  const std::vector<OfflineStageResult>& run() {
    if (progress_) progress_->run_started(results_.size());
    for (std::size_t k = results_.size(); k < tasks_.size(); ++k) {
      const auto start = std::chrono::steady_clock::now();
      OfflineStageResult r;
      r.task = tasks_[k].name;
      if (progress_) progress_->note("", "=== " + method_ + " stage " + std::to_string(k + 1) + "/" + std::to_string(tasks_.size()) + ": " + r.task + " ===");
      train_stage(k, r);
      for (std::size_t i = 0; i <= k; ++i) r.eval_sets.push_back(evaluate_task(i));
      if (!run_.policy_dir.empty()) save_policy_snapshot(snapshot_policy(policy()), stage_snapshot_dir(run_.policy_dir, k));
      r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      results_.push_back(std::move(r));
      if (progress_) {
        log_stage(results_.back());
        progress_->stage(stage_progress(k));
      }
    }
    return results_;
  }

  // Deterministic success rates of the current policy on task i, one per evaluation set.
  std::vector<double> evaluate_task(std::size_t i) {
    ActorCritic<T>& m = policy();
    PolicyRunner<T> runner(m.encoder, m.policy, m.store);
    return evaluation_sets(
        *tasks_.at(i).env, [&](const Observation& o) { return runner.deterministic_action(o); }, run_.eval_sets,
        run_.eval_episodes, seed_, i);
  }

  const std::vector<OfflineStageResult>& results() const { return results_; }
  const std::vector<ContinualTask>& tasks() const { return tasks_; }
  const std::vector<Archive>& datasets() const { return datasets_; }

 protected:
  OfflineSequence(std::string method, std::vector<ContinualTask> tasks, const std::vector<Archive>& datasets, OfflineRunConfig run,
                  std::uint64_t seed, ProgressSink* progress)
      : method_(std::move(method)), tasks_(std::move(tasks)), datasets_(datasets), run_((run.validate(), run)), seed_(seed), progress_(progress) {
    if (tasks_.empty()) throw std::invalid_argument(method_ + ": no tasks");
    if (datasets_.size() != tasks_.size())
      throw std::invalid_argument(method_ + ": " + std::to_string(datasets_.size()) + " datasets for " + std::to_string(tasks_.size()) + " tasks");
    for (std::size_t k = 0; k < tasks_.size(); ++k) {
      const ContinualTask& t = tasks_[k];
      const ReplayBuffer& d = datasets_[k].transitions;
      if (!t.env) throw std::invalid_argument(method_ + ": task '" + t.name + "' has no environment");
      if (datasets_[k].task != t.name)
        throw std::invalid_argument(method_ + ": dataset " + std::to_string(k) + " is of task '" + datasets_[k].task + "', task " +
                                    std::to_string(k) + " is '" + t.name + "'");
      if (d.empty()) throw std::invalid_argument(method_ + ": the dataset of task '" + t.name + "' is empty");
      const ObservationSpec spec = t.env->observation_spec();
      if (t.env->action_dim() != tasks_[0].env->action_dim() || spec.state_dim != tasks_[0].env->observation_spec().state_dim ||
          d.action_dim() != t.env->action_dim() || d.spec().state_dim != spec.state_dim || d.spec().cameras.size() != spec.cameras.size())
        throw std::invalid_argument(method_ + ": task '" + t.name + "' or its dataset differs in action or observation size");
    }
  }

  // Trains stage k on datasets()[k], filling gradient_steps, training_transitions, losses, metrics.
  virtual void train_stage(std::size_t k, OfflineStageResult& result) = 0;
  // The model whose encoder + actor is the deployable policy after the current stage.
  virtual ActorCritic<T>& policy() = 0;

  // Calls step() (returning the loss) `calls` times, each call `steps_per_call` gradient steps,
  // recording the loss curve; each point of it is also a progress line on the log.
  template <class Step>
  void train_loop(long long calls, OfflineStageResult& r, Step&& step, int steps_per_call = 1) {
    const auto start = std::chrono::steady_clock::now();
    double sum = 0;
    long long n = 0;
    for (long long s = 1; s <= calls; ++s) {
      r.last_loss = step();
      if (!std::isfinite(r.last_loss))
        throw std::runtime_error(method_ + ": loss is " + std::to_string(r.last_loss) + " at step " + std::to_string(s) + " of task '" +
                                 r.task + "'");
      sum += r.last_loss;
      ++n;
      if (run_.loss_log_interval > 0 && (s % run_.loss_log_interval == 0 || s == calls)) {
        r.loss_curve.emplace_back(r.gradient_steps + s * steps_per_call, sum / double(n));
        if (progress_)
          log_progress(r, s * steps_per_call, calls * steps_per_call,
                       std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        sum = 0;
        n = 0;
      }
    }
    r.gradient_steps += calls * steps_per_call;
  }

  ObservationSpec spec() const { return tasks_[0].env->observation_spec(); }
  int action_dim() const { return tasks_[0].env->action_dim(); }
  std::uint64_t seed() const { return seed_; }
  ProgressSink* progress() const { return progress_; }

 private:
  void log_progress(const OfflineStageResult& r, long long s, long long steps, double seconds) const {
    ProgressPoint p;
    p.source = method_ + " " + r.task;
    p.phase = "gradient";
    p.step = s;
    p.budget = steps;
    p.metrics = {{"loss", r.loss_curve.back().second}};
    p.elapsed_seconds = seconds;
    p.remaining_seconds = seconds / double(s) * double(steps - s);
    progress_->point(p);
  }

  void log_stage(const OfflineStageResult& r) const {
    std::string line = method_ + " " + r.task + ": " + std::to_string(r.gradient_steps) + " gradient steps on " +
                       std::to_string(r.training_transitions) + " transitions, last loss " + StreamProgress::format(r.last_loss) + ", " +
                       StreamProgress::format(r.wall_seconds) + " s; success on seen tasks:";
    for (std::size_t i = 0; i < r.eval_sets.size(); ++i) line += " " + tasks_[i].name + "=" + StreamProgress::format(mean_of(r.eval_sets[i]));
    progress_->note("", line);
  }

  ProgressStage stage_progress(std::size_t k) const {
    const OfflineStageResult& r = results_[k];
    ProgressStage p = finished_stage(results_, k, tasks_);
    p.metrics = {{"gradient_steps", double(r.gradient_steps)},
                 {"training_transitions", double(r.training_transitions)},
                 {"last_loss", r.last_loss}};
    for (const auto& [name, value] : r.metrics) p.metrics.push_back({name, value});  // DisCoRL: kl/<task>
    return p;
  }

  std::string method_;
  std::vector<ContinualTask> tasks_;
  const std::vector<Archive>& datasets_;
  OfflineRunConfig run_;
  std::uint64_t seed_;
  ProgressSink* progress_;
  std::vector<OfflineStageResult> results_;
};


struct SequentialBcConfig {
  ActorCriticConfig model;          // the policy architecture (critics are built but unused)
  long long steps = 10000;          // per task
  int batch = 256;
  AdamConfig adam{3e-4, 0.9, 0.999, 1e-8};
  std::vector<std::string> trained_groups{groups::encoder, groups::actor};
  OfflineRunConfig run;

  void validate() const {
    if (steps <= 0 || batch <= 0) throw std::invalid_argument("SequentialBcConfig: steps and batch must be positive");
    if (trained_groups.empty()) throw std::invalid_argument("SequentialBcConfig: trained_groups is empty");
  }
};

// Sequential BC: stage k minimises -mean log pi(a|s) (losses/bc.hpp) over batches drawn uniformly
// from the intervention/demonstration transitions of task k only.
template <class T>
class SequentialBC : public OfflineSequence<T> {
 public:
  SequentialBC(std::vector<ContinualTask> tasks, const std::vector<Archive>& datasets, SequentialBcConfig config, std::uint64_t seed,
               ProgressSink* progress = nullptr)
      : OfflineSequence<T>("SequentialBC", std::move(tasks), datasets, config.run, seed, progress),
        config_((config.validate(), std::move(config))),
        model_(this->spec(), this->action_dim(), config_.model, seed),
        mask_(model_.store.mask_of(config_.trained_groups)),
        adam_(model_.store, mask_, config_.adam),
        rng_(derive_seed(seed, seed_streams::offline_batches, 0)) {
    batch_.resize(this->spec(), config_.batch, this->action_dim());
  }
  SequentialBC(std::vector<ContinualTask>, std::vector<Archive>&&, SequentialBcConfig, std::uint64_t, ProgressSink* = nullptr) = delete;

  ActorCritic<T>& policy() override { return model_; }
  const SequentialBcConfig& config() const { return config_; }

  // One update on a batch from the given transitions of `data`; returns the NLL.
  double update(const ReplayBuffer& data, const std::vector<Eigen::Index>& indices) {
    std::uniform_int_distribution<std::size_t> pick(0, indices.size() - 1);
    for (Eigen::Index j = 0; j < config_.batch; ++j) batch_.set(data, j, indices[pick(rng_)]);
    tape_.reset(mask_);
    const Var<T> z = batch_.features(tape_, model_.encoder, model_.store);
    const Var<T> loss = bc_nll(model_.policy.forward(tape_, model_.store, z), tape_.view(batch_.action.data(), batch_.action.rows(), config_.batch));
    tape_.backward(loss);
    adam_.step(model_.store);
    return double(loss.value()(0, 0));
  }

  // Indices of the intervened (operator) transitions of a dataset.
  static std::vector<Eigen::Index> intervention_indices(const ReplayBuffer& data) {
    std::vector<Eigen::Index> idx;
    for (Eigen::Index i = 0; i < data.size(); ++i)
      if (data.intervened()(i)) idx.push_back(i);
    return idx;
  }

 protected:
  void train_stage(std::size_t k, OfflineStageResult& r) override {
    const ReplayBuffer& data = this->datasets()[k].transitions;
    const std::vector<Eigen::Index> idx = intervention_indices(data);
    if (idx.empty())
      throw std::invalid_argument("SequentialBC: the dataset of task '" + r.task + "' has no intervention or demonstration transitions");
    r.training_transitions = Eigen::Index(idx.size());
    this->train_loop(config_.steps, r, [&] { return update(data, idx); });
  }

 private:
  SequentialBcConfig config_;
  ActorCritic<T> model_;
  GroupMask mask_;
  Adam<T> adam_;
  std::mt19937_64 rng_;
  ObservationBatch<T> batch_;
  Tape<T> tape_;
};

enum class OfflineRl { Td3Bc, Sac };

inline OfflineRl offline_rl_from_string(const std::string& s) {
  if (s == "td3bc") return OfflineRl::Td3Bc;
  if (s == "sac") return OfflineRl::Sac;
  throw std::invalid_argument("offline RL algorithm '" + s + "' is not one of td3bc, sac");
}

struct SequentialOfflineRlConfig {
  OfflineRl algorithm = OfflineRl::Td3Bc;
  RlpdConfig rlpd;          // networks, gamma, tau, batch, Adam, routing (SAC: its temperature tuning too)
  Td3BcConfig td3bc;        // alpha 10, noise 0.2 clipped 0.5, policy delay 2
  long long steps = 256000; // gradient steps (critic updates) per task
  OfflineRunConfig run;

  void validate() const {
    rlpd.validate();
    td3bc.validate();
    if (steps <= 0) throw std::invalid_argument("SequentialOfflineRlConfig: steps must be positive");
  }
};

// Sequential offline RL on every transition of task k (online and intervened alike). SAC runs
// Rlpd::step(data, data), i.e. critic_actor_ratio critic updates and one actor + temperature
// update per learner step, steps / critic_actor_ratio learner steps (rounded up) per task.
template <class T>
class SequentialOfflineRL : public OfflineSequence<T> {
 public:
  SequentialOfflineRL(std::vector<ContinualTask> tasks, const std::vector<Archive>& datasets, SequentialOfflineRlConfig config,
                      std::uint64_t seed, ProgressSink* progress = nullptr)
      : OfflineSequence<T>(config.algorithm == OfflineRl::Td3Bc ? "TD3+BC" : "OfflineSAC", std::move(tasks), datasets, config.run, seed, progress),
        config_((config.validate(), std::move(config))),
        learner_(this->spec(), this->action_dim(), config_.rlpd, seed) {
    if (config_.algorithm == OfflineRl::Td3Bc) td3bc_ = std::make_unique<Td3Bc<T>>(learner_, config_.td3bc, derive_seed(seed, seed_streams::td3bc_noise, 0));
  }
  SequentialOfflineRL(std::vector<ContinualTask>, std::vector<Archive>&&, SequentialOfflineRlConfig, std::uint64_t,
                      ProgressSink* = nullptr) = delete;

  ActorCritic<T>& policy() override { return learner_.model(); }
  Rlpd<T>& learner() { return learner_; }
  Td3Bc<T>* td3bc() { return td3bc_.get(); }
  const SequentialOfflineRlConfig& config() const { return config_; }

 protected:
  void train_stage(std::size_t k, OfflineStageResult& r) override {
    const ReplayBuffer& data = this->datasets()[k].transitions;
    r.training_transitions = data.size();
    if (td3bc_) {
      this->train_loop(config_.steps, r, [&] { return td3bc_->step(data).critic_loss; });
    } else {
      const int ratio = config_.rlpd.critic_actor_ratio;
      this->train_loop((config_.steps + ratio - 1) / ratio, r, [&] { return learner_.step(data, data).critic_loss; }, ratio);
    }
  }

 private:
  SequentialOfflineRlConfig config_;
  Rlpd<T> learner_;
  std::unique_ptr<Td3Bc<T>> td3bc_;
};

// Hooks for a ContinualLoop run of independent experts (methods::finetune(),
// scratch_every_stage = true, ArchiveConfig capacity 0): after each stage's training the policy
// is recorded into (*experts)[k] and saved to expert_snapshot_dir(run_dir, k) (load_policy_snapshot).
template <class T>
StageHooks<T> expert_snapshot_hooks(std::shared_ptr<std::vector<PolicySnapshot<T>>> experts) {
  if (!experts) throw std::invalid_argument("expert_snapshot_hooks: no snapshot vector given");
  StageHooks<T> hooks;
  hooks.after_training = [experts](ContinualLoop<T>& method, std::size_t k, OnlineTrainer<T>&) {
    if (experts->size() < k + 1) experts->resize(k + 1);
    (*experts)[k] = snapshot_policy(method.learner().model());
    save_policy_snapshot((*experts)[k], expert_snapshot_dir(method.archives().root().parent_path(), k));
  };
  return hooks;
}

struct DisCoRlConfig {
  ActorCriticConfig model;            // the experts' and the student's architecture
  long long steps = 125000;           // distillation updates per consolidation
  int batch = 256;
  AdamConfig adam{3e-4, 0.9, 0.999, 1e-8};
  DistillLoss loss = DistillLoss::ReverseKL;
  TaskSampling sampling = TaskSampling::Balanced;
  std::vector<std::string> trained_groups{groups::encoder, groups::actor};
  bool warm_start = false;            // true: the student of stage k starts from that of stage k - 1
  OfflineRunConfig run;

  void validate() const {
    if (steps <= 0 || batch <= 0) throw std::invalid_argument("DisCoRlConfig: steps and batch must be positive");
    if (trained_groups.empty()) throw std::invalid_argument("DisCoRlConfig: trained_groups is empty");
  }
};

// DisCoRL: the outputs (mu, log sigma) of expert k on the states of datasets[k] are cached once;
// after stage k a student (fresh from the run seed, or warm-started) minimises the distillation
// loss (reverse KL by default) on batches drawn task-balanced over tasks 0..k, each state paired
// with its own task's expert. The student is the evaluated policy.
template <class T>
class DisCoRL : public OfflineSequence<T> {
 public:
  DisCoRL(std::vector<ContinualTask> tasks, const std::vector<Archive>& datasets, std::vector<PolicySnapshot<T>> experts,
          DisCoRlConfig config, std::uint64_t seed, ProgressSink* progress = nullptr)
      : OfflineSequence<T>("DisCoRL", std::move(tasks), datasets, config.run, seed, progress),
        config_((config.validate(), std::move(config))),
        experts_(std::move(experts)),
        teacher_(this->spec(), this->action_dim(), config_.model, seed) {
    if (experts_.size() != this->tasks().size())
      throw std::invalid_argument("DisCoRL: " + std::to_string(experts_.size()) + " experts for " + std::to_string(this->tasks().size()) +
                                  " tasks");
    for (std::size_t k = 0; k < experts_.size(); ++k) load_policy(teacher_, experts_[k], "DisCoRL: expert " + std::to_string(k));
    new_student();
  }
  DisCoRL(std::vector<ContinualTask>, std::vector<Archive>&&, std::vector<PolicySnapshot<T>>, DisCoRlConfig, std::uint64_t,
          ProgressSink* = nullptr) = delete;

  ActorCritic<T>& policy() override { return *student_; }
  const DisCoRlConfig& config() const { return config_; }
  // Expert k's cached outputs on its dataset (available from stage k on).
  const typename TeacherCache<T>::Task& expert_outputs(std::size_t k) const { return outputs_.at(k); }

  // Mean distillation loss of the current student against expert i over all of dataset i.
  double loss_to_expert(std::size_t i, Eigen::Index chunk = 1024) {
    const ReplayBuffer& data = this->datasets().at(i).transitions;
    const auto& out = outputs_.at(i);
    const ActorCritic<T>& s = *student_;
    ObservationBatch<T> b;
    double sum = 0;
    for_each_chunk(s.encoder, s.policy, s.store, data, chunk, b, [&](Tape<T>& t, const GaussianParams<T>& p, Eigen::Index start) {
      const Eigen::Index n = p.mean.cols();
      const Var<T> loss = distill_loss(config_.loss, p, t.constant(out.mean.middleCols(start, n)), t.constant(out.log_std.middleCols(start, n)));
      sum += double(loss.value()(0, 0)) * double(n);
    });
    return sum / double(data.size());
  }

 protected:
  void train_stage(std::size_t k, OfflineStageResult& r) override {
    cache_expert(k);
    if (k > 0 && !config_.warm_start) new_student();
    std::vector<long long> sizes;
    for (std::size_t i = 0; i <= k; ++i) sizes.push_back(this->datasets()[i].transitions.size());
    TaskSampler sampler(sizes, config_.sampling, derive_seed(this->seed(), seed_streams::offline_distillation_sampler, k));
    r.training_transitions = 0;
    for (long long s : sizes) r.training_transitions += s;
    this->train_loop(config_.steps, r, [&] { return update(sampler); });
    for (std::size_t i = 0; i <= k; ++i) r.metrics["kl/" + this->tasks()[i].name] = loss_to_expert(i);
  }

 private:
  void new_student() {
    student_ = std::make_unique<ActorCritic<T>>(this->spec(), this->action_dim(), config_.model, derive_seed(this->seed(), seed_streams::offline_student, 0));
    mask_ = student_->store.mask_of(config_.trained_groups);
    adam_ = std::make_unique<Adam<T>>(student_->store, mask_, config_.adam);
  }

  // Runs expert k over the datasets and keeps its outputs on dataset k. TeacherCache::build goes
  // over every dataset given, so this costs one forward pass per dataset and expert.
  void cache_expert(std::size_t k) {
    if (outputs_.size() > k) return;
    load_policy(teacher_, experts_[k], "DisCoRL: expert " + std::to_string(k));
    TeacherCache<T> cache;
    cache.build(teacher_.encoder, teacher_.policy, teacher_.store, this->datasets(), parameter_hash(teacher_.store, {groups::encoder, groups::actor}));
    outputs_.push_back(cache.tasks()[k]);
  }

  double update(TaskSampler& sampler) {
    return step_.update(*student_, *adam_, mask_, config_.loss, sampler, this->datasets(), outputs_, config_.batch);
  }

  DisCoRlConfig config_;
  std::vector<PolicySnapshot<T>> experts_;
  ActorCritic<T> teacher_;
  std::unique_ptr<ActorCritic<T>> student_;
  GroupMask mask_;
  std::unique_ptr<Adam<T>> adam_;
  std::vector<typename TeacherCache<T>::Task> outputs_;
  DistillationStep<T> step_;
};

}  // namespace cider

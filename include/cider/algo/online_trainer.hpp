#pragma once
// The human-in-the-loop training loop over the Env interface: operator demonstrations into the
// demo buffer, then episodes of the stochastic policy with the operator hook attached (every
// transition into the online buffer, intervened ones into the demo buffer too), learner steps per
// env step, periodic deterministic evaluation and a success criterion (evaluation success rate at
// or above a threshold). Checkpoints at episode ends hold everything needed to continue exactly:
// learner, optimisers, buffers, generators and counters. An EpisodeSource replaces the trainer's
// own episodes (e.g. episodes from actor processes: fleet/fleet_episodes.hpp); the demonstrations,
// evaluations, criterion and hand-over stay the trainer's.

#include "cider/algo/learner_checkpoint.hpp"
#include "cider/core/fields_json.hpp"
#include "cider/detail/seed.hpp"
#include "cider/eval/evaluate.hpp"
#include "cider/eval/progress.hpp"
#include "cider/nn/policy_runner.hpp"

#include <chrono>
#include <deque>
#include <functional>
#include <optional>

namespace cider {

struct TrainerConfig {
  int demonstrations = 15;
  long long max_env_steps = 30000;
  int learner_steps_per_env_step = 1;
  long long learning_starts = 0;    // online transitions collected before the first learner step
  long long eval_interval = 1000;   // env steps between evaluations (0: never)
  int eval_episodes = 20;
  double success_threshold = 0.9;   // criterion: deterministic evaluation success >= threshold ...
  int success_streak = 2;           // ... in this many consecutive evaluations
  bool stop_on_success = true;
  // false: the policy's own transition into an operator takeover is stored in the online buffer as
  // terminal (its reward kept, no bootstrap), so the operator's recovery is not credited to the policy's
  // action. With true (plain bootstrapping) a policy can earn value by provoking takeovers: on
  // the Bullet socket insertion it learned to press on the fixture until the operator inserted
  // the plug (docs/results.md).
  bool bootstrap_into_takeover = false;
  // A run that ends without meeting the criterion hands over the parameters of its best periodic
  // evaluation (the later one on ties) when they scored higher than the last: online RL on
  // contact-rich tasks swings between evaluations, and the last policy is then the deployable one
  // by accident. The periodic evaluations use other episodes than a success matrix's
  // evaluation sets, so this is model selection on held-out episodes.
  bool restore_best = true;
  // With restore_best: hand over the best evaluation's parameters also when the criterion was met
  // (a run that trains on past it, stop_on_success false, can end in a swing below its best).
  bool restore_best_if_solved = false;
  // > 0: the evaluated and deployed policy is a Polyak average of the trained one (encoder and
  // actor groups), average <- (1 - rate) average + rate online after every learner step (and the
  // updates a caller adds after it); run() ends by copying the average into the trained groups, so
  // what a run hands over (to the next stage, as a teacher, to a robot) is the average. 0: the
  // trained policy itself (the paper's).
  double policy_average = 0;
  Eigen::Index online_capacity = 200000;
  Eigen::Index demo_capacity = 100000;
  long long log_interval = 1000;    // env steps between progress lines (0: silent)
  std::string checkpoint_dir;       // empty: no checkpoints
  long long checkpoint_interval = 5000;  // env steps between checkpoints (taken at episode ends)

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("demonstrations", c.demonstrations, Range::closed(0, kMaxEpisodes));
    v.number("max_env_steps", c.max_env_steps, Range::closed(1, kMaxSteps));
    v.number("learner_steps_per_env_step", c.learner_steps_per_env_step, Range::closed(0, 1000));
    v.number("learning_starts", c.learning_starts, Range::closed(0, kMaxSteps));
    v.number("eval_interval", c.eval_interval, Range::closed(0, kMaxSteps));
    v.number("eval_episodes", c.eval_episodes, Range::closed(1, kMaxEpisodes));
    v.number("success_threshold", c.success_threshold, Range::closed(0, 1));
    v.number("success_streak", c.success_streak, Range::closed(1, kMaxEpisodes));
    v.value("stop_on_success", c.stop_on_success);
    v.value("bootstrap_into_takeover", c.bootstrap_into_takeover);
    v.value("restore_best", c.restore_best);
    v.value("restore_best_if_solved", c.restore_best_if_solved);
    v.number("policy_average", c.policy_average, Range::closed(0, 1));
    v.number("online_capacity", c.online_capacity, Range::closed(1, kMaxCapacity));
    v.number("demo_capacity", c.demo_capacity, Range::closed(1, kMaxCapacity));
    v.number("log_interval", c.log_interval, Range::closed(0, kMaxSteps));
    v.value("checkpoint_dir", c.checkpoint_dir);
    v.number("checkpoint_interval", c.checkpoint_interval, Range::closed(1, kMaxSteps));
  }
  void validate(const std::string& where = "TrainerConfig") const { check_config(*this, where); }
};

struct EvalPoint {
  long long env_steps;
  double success;
};

// JSON form of an evaluation point: [env_steps, success].
inline json config_value_to_json(const EvalPoint& p) { return {p.env_steps, p.success}; }
inline void config_value_from_json(const json& j, EvalPoint& p, const std::string& where) {
  if (!j.is_array() || j.size() != 2) throw std::runtime_error(where + ": expected [env_steps, success]");
  p = {json_as<long long>(j[0], where), json_as<double>(j[1], where)};
}

// The loop's state; its JSON form (fields) goes into checkpoints and stage progress.
struct TrainerState {
  long long env_steps = 0, episodes = 0, interventions = 0, learner_steps = 0, eval_episodes = 0;
  long long demonstration_transitions = 0;  // the first ones in the demo buffer
  bool demonstrations_done = false;
  bool solved = false;
  long long solved_at = -1;  // env steps when the criterion was first met
  double best_success = -1;  // best periodic evaluation so far ...
  long long best_at = -1;    // ... and its env steps
  bool restored_best = false;  // the run ended by restoring the parameters of best_at
  long long next_eval = 0, next_checkpoint = 0;
  int streak = 0;  // consecutive evaluations at or above the threshold
  std::vector<EvalPoint> curve;
  std::deque<int> recent_success;  // last 20 training episodes
  double wall_seconds = 0;
  RlpdStats last_stats;  // not saved

  template <class Self, class Visit>
  static void fields(Self& s, Visit& v) {
    v.value("env_steps", s.env_steps);
    v.value("episodes", s.episodes);
    v.value("interventions", s.interventions);
    v.value("learner_steps", s.learner_steps);
    v.value("eval_episodes", s.eval_episodes);
    v.value("demonstrations_done", s.demonstrations_done);
    v.value("demonstration_transitions", s.demonstration_transitions);
    v.value("solved", s.solved);
    v.value("solved_at", s.solved_at);
    v.value("best_success", s.best_success);
    v.value("best_at", s.best_at);
    v.value("restored_best", s.restored_best);
    v.value("next_eval", s.next_eval);
    v.value("next_checkpoint", s.next_checkpoint);
    v.value("streak", s.streak);
    v.value("curve", s.curve);
    v.value("recent_success", s.recent_success);
    v.value("wall_seconds", s.wall_seconds);
  }
};

inline json to_json(const TrainerState& state) { return write_fields(state); }
inline TrainerState trainer_state_from_json(const json& j, const std::string& where) {
  TrainerState s;
  read_record(j, where, s);
  return s;
}

template <class T>
class OnlineTrainer;

// Where a trainer's online episodes come from when not from its own env. collect() stores at
// least one whole episode in trainer.online() / trainer.demo() under the trainer's buffer rules,
// reports it with count_env_steps() and count_episode(), and reports every learner step it makes
// meanwhile with after_learner_step(); finish() is called once when training ends (before the
// final evaluation and hand-over).
template <class T>
class EpisodeSource {
 public:
  virtual ~EpisodeSource() = default;
  virtual void collect(OnlineTrainer<T>& trainer) = 0;
  virtual void finish(OnlineTrainer<T>& trainer) { (void)trainer; }
  // Appends the source's own metrics to each progress point (a fleet's per-actor rates).
  virtual void progress_metrics(std::vector<ProgressMetric>& metrics) { (void)metrics; }
};

template <class T>
class OnlineTrainer {
 public:
  // Runs after every learner step (Interactive Distillation adds its updates here).
  using AfterLearnerStep = std::function<void()>;
  // Appends metrics of the caller's to each progress point (e.g. the distillation loss).
  using ExtraMetrics = std::function<void(std::vector<ProgressMetric>&)>;

  // Progress points every config.log_interval env steps and at every evaluation go to `progress`
  // (none: silent).
  OnlineTrainer(Env& env, Operator* op, Rlpd<T>& learner, TrainerConfig config, std::uint64_t seed,
                ProgressSink* progress = nullptr)
      : env_(env),
        operator_(op),
        learner_(learner),
        config_((config.validate(), std::move(config))),
        seed_(seed),
        progress_(progress),
        online_(env.observation_spec(), env.action_dim(), config_.online_capacity),
        demo_(env.observation_spec(), env.action_dim(), config_.demo_capacity),
        runner_(learner.model().encoder, learner.model().policy, learner.model().store) {
    if (env.action_dim() != learner.model().action_dim())
      throw std::invalid_argument("OnlineTrainer: env has " + std::to_string(env.action_dim()) + " action dims, learner " +
                                  std::to_string(learner.model().action_dim()));
    state_.next_eval = config_.eval_interval;
    state_.next_checkpoint = config_.checkpoint_interval;
  }

  void set_after_learner_step(AfterLearnerStep f) { after_step_ = std::move(f); }
  void set_extra_metrics(ExtraMetrics f) { extra_metrics_ = std::move(f); }
  // Episodes from `source` (not owned; nullptr: the trainer's own env) from the next run() on.
  void set_episode_source(EpisodeSource<T>* source) { source_ = source; }
  // From the next learner step on, the actor's batches take their online half only from online()'s
  // rows from `begin` on (0, the default: from every row; Rlpd::step).
  void set_actor_online_begin(Eigen::Index begin) { actor_online_begin_ = begin; }

  // Trains until the success criterion holds (if stop_on_success) or the env-step budget is spent.
  const TrainerState& run() {
    run_start_ = std::chrono::steady_clock::now();
    wall_before_ = state_.wall_seconds;
    if (state_.env_steps < config_.max_env_steps) state_.restored_best = false;  // more training: hand over again at the end
    if (config_.policy_average > 0 && average_.empty()) start_average();
    if (!state_.demonstrations_done) collect_demonstrations();
    if (config_.eval_interval > 0 && state_.curve.empty()) evaluate_now();  // the starting point of the curve (forward transfer)
    while (state_.env_steps < config_.max_env_steps && !(state_.solved && config_.stop_on_success)) {
      if (source_) source_->collect(*this);
      else run_episode();
      state_.wall_seconds = elapsed();
      if (config_.eval_interval > 0 && state_.env_steps >= state_.next_eval) {
        evaluate_now();
        while (state_.next_eval <= state_.env_steps) state_.next_eval += config_.eval_interval;
      }
      if (!config_.checkpoint_dir.empty() && state_.env_steps >= state_.next_checkpoint) {
        save(config_.checkpoint_dir);
        while (state_.next_checkpoint <= state_.env_steps) state_.next_checkpoint += config_.checkpoint_interval;
      }
    }
    if (source_) source_->finish(*this);
    if (config_.restore_best && (!state_.solved || config_.restore_best_if_solved) && !state_.restored_best && !state_.curve.empty() &&
        state_.curve.back().success < state_.best_success)
      restore_best();
    state_.wall_seconds = elapsed();
    if (!config_.checkpoint_dir.empty()) save(config_.checkpoint_dir);  // the trained policy, so that a resume continues it
    if (config_.policy_average > 0 && !state_.restored_best) deploy_average();  // (best_ holds an average already)
    return state_;
  }

  // Deterministic success rate now (counts toward evaluation episodes spent).
  double evaluate_now() {
    const AverageInUse in_use(*this);
    const EvalResult r = evaluate(env_, [&](const Observation& o) { return runner_.deterministic_action(o); },
                                  config_.eval_episodes, derive_seed(seed_, seed_streams::evaluation, std::uint64_t(state_.curve.size())));
    state_.eval_episodes += r.episodes;
    state_.curve.push_back({state_.env_steps, r.success_rate()});
    state_.streak = r.success_rate() >= config_.success_threshold ? state_.streak + 1 : 0;
    if (config_.restore_best && r.success_rate() >= state_.best_success) {
      state_.best_success = r.success_rate();
      state_.best_at = state_.env_steps;
      const ParamStore<T>& store = learner_.model().store;
      best_.resize(std::size_t(store.num_groups()));
      for (int g = 0; g < store.num_groups(); ++g) best_[std::size_t(g)] = store.values(g);
    }
    if (!state_.solved && state_.streak >= config_.success_streak) {
      state_.solved = true;
      state_.solved_at = state_.env_steps;
    }
    log_line("eval");
    return r.success_rate();
  }

  void save(const std::string& dir) const {
    CheckpointWriter w(dir);
    save_learner_and_buffers(w, learner_, online_, demo_);
    const ParamStore<T>& store = learner_.model().store;
    for (std::size_t g = 0; g < best_.size(); ++g) w.add(best_tensor(store, int(g)), Shape{std::size_t(best_[g].size())}, best_[g].data());
    for (std::size_t i = 0; i < average_.size(); ++i)
      w.add(average_tensor(store, averaged_groups_[i]), Shape{std::size_t(average_[i].size())}, average_[i].data());
    json& m = w.meta();
    m["trainer"] = to_json(state_);
    w.commit();
  }

  // Restores a checkpoint written by save() (same env, learner and config); all-or-nothing.
  void resume(const std::string& dir) {
    const CheckpointReader r(dir);
    CheckpointRestore restore(r);
    stage_restore_learner_and_buffers(r, restore, learner_, online_, demo_);
    TrainerState s = trainer_state_from_json(json_member(r.meta(), "trainer", "checkpoint meta"), "checkpoint meta.trainer");
    std::vector<VectorX<T>> best;
    if (s.best_at >= 0 && config_.restore_best) {
      const ParamStore<T>& store = learner_.model().store;
      for (int g = 0; g < store.num_groups(); ++g) {
        VectorX<T> v(store.values(g).size());
        r.copy_to(best_tensor(store, g), Shape{std::size_t(v.size())}, v.data(), "OnlineTrainer");
        best.push_back(std::move(v));
      }
    }
    std::vector<VectorX<T>> average;
    if (config_.policy_average > 0 && r.has(average_tensor(learner_.model().store, averaged_group_indices().front()))) {
      const ParamStore<T>& store = learner_.model().store;
      for (int g : averaged_group_indices()) {
        VectorX<T> v(store.values(g).size());
        r.copy_to(average_tensor(store, g), Shape{std::size_t(v.size())}, v.data(), "OnlineTrainer");
        average.push_back(std::move(v));
      }
    } else if (config_.policy_average > 0 && s.learner_steps > 0) {
      throw std::runtime_error("OnlineTrainer: checkpoint " + dir + " holds no averaged policy (trainer/average/*) but policy_average is " +
                               std::to_string(config_.policy_average) + " and it has made learner steps: it was written without averaging");
    }
    restore.on_commit([this, s, best, average] {
      state_ = s;
      best_ = best;
      average_ = average;
      averaged_groups_ = average.empty() ? std::vector<int>{} : averaged_group_indices();
    });
    restore.commit();
  }

  // For an EpisodeSource: one learner step was made on online() and demo() with these stats
  // (the caller's after-step hook and the policy average follow it, as in the trainer's own episodes).
  void after_learner_step(const RlpdStats& stats) {
    state_.last_stats = stats;
    ++state_.learner_steps;
    if (after_step_) after_step_();
    if (!average_.empty()) update_average();
  }
  // For an EpisodeSource: n more online transitions were stored, `interventions` of them the
  // operator's (a progress line at every log_interval crossed).
  void count_env_steps(long long n, long long interventions) {
    const long long before = state_.env_steps;
    state_.env_steps += n;
    state_.interventions += interventions;
    if (config_.log_interval > 0 && state_.env_steps / config_.log_interval > before / config_.log_interval) {
      state_.wall_seconds = elapsed();
      log_line("train");
    }
  }
  // For an EpisodeSource: one more episode ended; its success, if the source knows it.
  void count_episode(std::optional<bool> success) {
    ++state_.episodes;
    if (!success) return;
    state_.recent_success.push_back(*success ? 1 : 0);
    if (state_.recent_success.size() > 20) state_.recent_success.pop_front();
  }

  const TrainerState& state() const { return state_; }
  std::uint64_t seed() const { return seed_; }
  Rlpd<T>& learner() { return learner_; }
  ReplayBuffer& online() { return online_; }
  ReplayBuffer& demo() { return demo_; }
  PolicyRunner<T>& runner() { return runner_; }
  const TrainerConfig& config() const { return config_; }

 private:
  void collect_demonstrations() {
    if (config_.demonstrations > 0 && !operator_)
      throw std::invalid_argument("OnlineTrainer: demonstrations requested but no operator given");
    Operator* attached = env_.get_operator();
    env_.set_operator(nullptr);
    for (int d = 0; d < config_.demonstrations; ++d) {
      const std::uint64_t episode_seed = derive_seed(seed_, seed_streams::demonstration, std::uint64_t(d));
      Observation obs = env_.reset(episode_seed);
      operator_->on_reset(obs, episode_seed);
      for (bool done = false; !done;) {
        const std::optional<Vector> a = operator_->demonstrate(obs);
        if (!a) throw std::invalid_argument("OnlineTrainer: the operator cannot demonstrate");
        const StepResult s = env_.step(*a);
        demo_.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, true);
        done = s.terminated || s.truncated;
        obs = s.observation;
      }
    }
    env_.set_operator(attached ? attached : operator_);
    state_.demonstrations_done = true;
    state_.demonstration_transitions = demo_.size();
  }

  static std::string best_tensor(const ParamStore<T>& store, int g) { return "trainer/best/" + store.group_at(g).name; }
  static std::string average_tensor(const ParamStore<T>& store, int g) { return "trainer/average/" + store.group_at(g).name; }

  // The deployable policy's groups.
  std::vector<int> averaged_group_indices() const {
    const ParamStore<T>& store = learner_.model().store;
    return {store.require_group(groups::encoder), store.require_group(groups::actor)};
  }
  void start_average() {
    averaged_groups_ = averaged_group_indices();
    average_.clear();
    for (int g : averaged_groups_) average_.push_back(learner_.model().store.values(g));
  }
  void update_average() {
    const T rate = T(config_.policy_average);
    const ParamStore<T>& store = learner_.model().store;
    for (std::size_t i = 0; i < average_.size(); ++i) average_[i] += rate * (store.values(averaged_groups_[i]) - average_[i]);
  }
  void deploy_average() {
    ParamStore<T>& store = learner_.model().store;
    for (std::size_t i = 0; i < average_.size(); ++i) store.values(averaged_groups_[i]) = average_[i];
  }
  // While alive, the averaged policy's values are in the store (swapped, so no copy is made).
  struct AverageInUse {
    explicit AverageInUse(OnlineTrainer& t) : trainer(t) { swap(); }
    ~AverageInUse() { swap(); }
    AverageInUse(const AverageInUse&) = delete;
    AverageInUse& operator=(const AverageInUse&) = delete;
    void swap() {
      ParamStore<T>& store = trainer.learner_.model().store;
      for (std::size_t i = 0; i < trainer.average_.size(); ++i) store.values(trainer.averaged_groups_[i]).swap(trainer.average_[i]);
    }
    OnlineTrainer& trainer;
  };

  void restore_best() {
    ParamStore<T>& store = learner_.model().store;
    for (int g = 0; g < store.num_groups(); ++g) store.values(g) = best_.at(std::size_t(g));
    state_.restored_best = true;
    if (progress_ && config_.log_interval > 0)
      progress_->note(env_.name(), std::string(state_.solved ? "last evaluation below the best" : "criterion not met") +
                                       ": restored the parameters of the evaluation at step " + std::to_string(state_.best_at) +
                                       " (success " + StreamProgress::format(state_.best_success) + ", last " +
                                       StreamProgress::format(state_.curve.back().success) + ")");
  }

  void run_episode() {
    env_.set_operator(operator_);
    const std::uint64_t index = std::uint64_t(state_.episodes);
    runner_.seed(derive_seed(seed_, seed_streams::policy, index));
    Observation obs = env_.reset(derive_seed(seed_, seed_streams::training, index));
    bool success = false;
    bool policy_acted_last = false;  // the previous step of this episode was the policy's
    for (bool done = false; !done;) {
      const Vector proposal = runner_.act(obs, false).template cast<float>();
      const StepResult s = env_.step(proposal);
      if (s.intervened && policy_acted_last && !config_.bootstrap_into_takeover) online_.set_terminated(online_.last_index());
      online_.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, s.intervened);
      policy_acted_last = !s.intervened;
      if (s.intervened) demo_.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, true);
      success = success || s.success;
      done = s.terminated || s.truncated;
      obs = s.observation;
      if (state_.env_steps + 1 > config_.learning_starts)
        for (int u = 0; u < config_.learner_steps_per_env_step; ++u) after_learner_step(learner_.step(online_, demo_, actor_online_begin_));
      count_env_steps(1, s.intervened ? 1 : 0);
    }
    count_episode(success);
  }

  double elapsed() const { return wall_before_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start_).count(); }

  void log_line(const char* what) const {
    if (!progress_ || config_.log_interval == 0) return;
    double recent = 0;
    for (int s : state_.recent_success) recent += s;
    if (!state_.recent_success.empty()) recent /= double(state_.recent_success.size());
    const double per_step = state_.env_steps ? state_.wall_seconds / double(state_.env_steps) : 0;
    ProgressPoint p;
    p.source = env_.name();
    p.phase = what;
    p.step = state_.env_steps;
    p.budget = config_.max_env_steps;
    p.metrics = {{"ep", double(state_.episodes)}};
    if (!state_.recent_success.empty()) p.metrics.push_back({"train-success(20)", recent});
    if (!state_.curve.empty()) p.metrics.push_back({"eval", state_.curve.back().success});
    p.metrics.insert(p.metrics.end(), {{"Q", state_.last_stats.q_mean},
                                       {"critic", state_.last_stats.critic_loss},
                                       {"actor", state_.last_stats.actor_loss},
                                       {"alpha", state_.last_stats.temperature},
                                       {"H", state_.last_stats.entropy},
                                       {"y", state_.last_stats.target_mean},
                                       {"y-entropy", state_.last_stats.target_entropy_term}});
    if (extra_metrics_) extra_metrics_(p.metrics);
    if (source_) source_->progress_metrics(p.metrics);
    p.metrics.push_back({"interventions", double(state_.interventions)});
    p.elapsed_seconds = state_.wall_seconds;
    p.remaining_seconds = per_step * double(std::max(0LL, config_.max_env_steps - state_.env_steps));
    progress_->point(p);
  }

  Env& env_;
  Operator* operator_;
  Rlpd<T>& learner_;
  TrainerConfig config_;
  std::uint64_t seed_;
  ProgressSink* progress_;
  ReplayBuffer online_, demo_;
  PolicyRunner<T> runner_;
  TrainerState state_;
  std::vector<VectorX<T>> best_;  // parameters of every group at state_.best_at
  std::vector<int> averaged_groups_;      // with policy_average > 0: the encoder and actor groups ...
  std::vector<VectorX<T>> average_;       // ... and their Polyak averages
  AfterLearnerStep after_step_;
  ExtraMetrics extra_metrics_;
  EpisodeSource<T>* source_ = nullptr;
  Eigen::Index actor_online_begin_ = 0;
  std::chrono::steady_clock::time_point run_start_;
  double wall_before_ = 0;
};

}  // namespace cider

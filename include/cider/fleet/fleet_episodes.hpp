#pragma once
// An OnlineTrainer's episodes from actor processes over ZeroMQ: a FleetLearner on the trainer's
// own learner and buffers. The trainer keeps everything but the acting: the demonstrations (it
// records them before the actors start), the evaluations, the criterion and the hand-over.
//
//   OnlineTrainer<float> trainer(env, op, rlpd, tc, seed);
//   FleetEpisodes<float> episodes(lc, trainer, {start_actors, supervise, stop_actors});
//   trainer.set_episode_source(&episodes);
//   trainer.run();  // the first collect() publishes the policy and starts the actors; finish() stops them
//
// The learner makes at most TrainerConfig::learner_steps_per_env_step learner steps per policy
// transition received (the actors pace themselves to it with ActorConfig::max_backlog), and at
// the end the steps still owed to that ratio. It reports each one to the trainer, so that its
// after-step hook (a continual run's distillation updates) and the policy average follow every
// learner step as in the trainer's own episodes.
// Episodes count when stored. Their success is not in the transitions message, so progress
// lines have no train-success. A run over actors is not bit-reproducible (the interleaving of
// learner steps and arriving episodes depends on timing).

#include "cider/algo/online_trainer.hpp"
#include "cider/fleet/learner.hpp"

#include <chrono>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace cider::fleet {

// What the learner needs to know of the actors of one training run; each may be empty.
template <class T>
struct FleetActorHooks {
  std::function<void(const std::string& endpoint)> start;  // once, after the first publish: start the actors
  std::function<void()> supervise;                          // about every 100 ms while waiting (e.g. restart a dead actor)
  std::function<void(FleetLearner<T>&)> stop;              // at the end of training, after broadcast_stop: wait for them
};

template <class T>
class FleetEpisodes : public EpisodeSource<T> {
 public:
  // config's ratio, learning_starts and bootstrap rule are replaced by the trainer's; its
  // capacities are not used (the trainer's buffers are).
  FleetEpisodes(LearnerConfig config, OnlineTrainer<T>& trainer, FleetActorHooks<T> hooks)
      : fleet_(with_trainer_rules(std::move(config), trainer.config()), trainer.learner(), trainer.online(), trainer.demo()),
        hooks_(std::move(hooks)) {
    fleet_.set_after_learner_step([this, &trainer] { trainer.after_learner_step(fleet_.last_step_stats()); });
  }

  void collect(OnlineTrainer<T>& trainer) override {
    if (!started_) {
      fleet_.publish();  // the policy the actors start with (a continual stage's is not their initial one)
      if (hooks_.start) hooks_.start(fleet_.endpoint());
      started_ = true;
    }
    const LearnerStats before = fleet_.stats();
    auto next_supervision = std::chrono::steady_clock::now();
    while (fleet_.stats().episodes == before.episodes) {
      fleet_.poll(0);
      if (!fleet_.step()) fleet_.poll(2);
      if (hooks_.supervise && std::chrono::steady_clock::now() >= next_supervision) {
        hooks_.supervise();
        next_supervision = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
      }
    }
    const LearnerStats& now = fleet_.stats();
    trainer.count_env_steps(now.env_steps - before.env_steps, now.interventions - before.interventions);
    for (long long e = before.episodes; e < now.episodes; ++e) trainer.count_episode(std::nullopt);
  }

  // Per actor since the previous point: env steps of its committed episodes per second
  // ("actor<id>_env_steps_per_s") and the newest parameter version it acted with
  // ("actor<id>_version"); then the newest published version ("param_version").
  void progress_metrics(std::vector<ProgressMetric>& metrics) override {
    const auto now = std::chrono::steady_clock::now();
    for (std::uint32_t id : fleet_.actor_ids()) {
      const std::string name = "actor" + std::to_string(id);
      const long long steps = fleet_.committed_env_steps(id);
      const auto last = rates_.find(id);
      if (last != rates_.end()) {
        const double seconds = std::chrono::duration<double>(now - last->second.second).count();
        metrics.push_back({name + "_env_steps_per_s", seconds > 0 ? double(steps - last->second.first) / seconds : 0.0});
      }
      metrics.push_back({name + "_version", double(fleet_.acted_version(id))});
      rates_[id] = {steps, now};
    }
    metrics.push_back({"param_version", double(fleet_.stats().version)});
  }

  void finish(OnlineTrainer<T>& trainer) override {
    (void)trainer;
    if (!started_ || finished_) return;
    finished_ = true;
    fleet_.broadcast_stop();
    if (hooks_.stop) hooks_.stop(fleet_);
    while (fleet_.backlog() > 0 && fleet_.step()) {  // the learner steps still owed to the ratio (actors run ahead)
    }
  }

  FleetLearner<T>& learner() { return fleet_; }
  const LearnerStats& stats() const { return fleet_.stats(); }

 private:
  static LearnerConfig with_trainer_rules(LearnerConfig c, const TrainerConfig& t) {
    if (t.learner_steps_per_env_step < 1)
      throw std::invalid_argument("FleetEpisodes: learner_steps_per_env_step must be at least 1 (a fleet learner's ratio 0 means no limit)");
    c.max_learner_steps_per_env_step = t.learner_steps_per_env_step;
    c.learning_starts = t.learning_starts;
    c.bootstrap_into_takeover = t.bootstrap_into_takeover;
    return c;
  }

  FleetLearner<T> fleet_;
  FleetActorHooks<T> hooks_;
  bool started_ = false, finished_ = false;
  std::map<std::uint32_t, std::pair<long long, std::chrono::steady_clock::time_point>> rates_;  // per actor: steps and time at the last point
};

}  // namespace cider::fleet

#pragma once
// cider::metrics: a ProgressSink that writes a run's metrics where TensorBoard and pandas read
// them, beside the progress lines (hand it and a StreamProgress to a ProgressTee). One folder per
// run (run_folder(): DIR/<label or method>-s<seed>) holds
//   events.out.tfevents.<unix seconds>.<host>   TensorBoard's event file (event_file.hpp)
//   metrics.jsonl                               the same values, one JSON object a line:
//     {"stage": 2, "step": 1200, "tag": "reach_1/critic_loss", "value": 0.0123, "wall_time": 1718000000.25}
//     (stage: the 1-based stage the value belongs to; value in double precision, null if not finite)
//
// Tags. A progress point of source <s> (the task; "<method> <task>" for the offline methods,
// characters other than A-Z a-z 0-9 _ . - replaced by _) at step <n> (env steps into the stage;
// gradient steps for the offline methods) gives, at step <n>:
//   <s>/eval_success       from evaluation points only (phase "eval"): the new evaluation
//   <s>/train_success_20   success of the last 20 training episodes
//   <s>/q_mean  <s>/critic_loss  <s>/actor_loss  <s>/temperature  <s>/entropy
//   <s>/td_target  <s>/td_target_entropy   the last learner step's statistics (RlpdStats)
//   <s>/distill_loss       the mean distillation loss since the previous point (CIDER, stages > 1)
//   <s>/interventions  <s>/episodes        counters of the stage so far
//   <s>/loss               an offline method's loss curve
//   <s>/wall_seconds       the stage's training time so far
//   (a metric of another name: <s>/<name>). A finished stage k (1-based) gives, at step k:
//   success/<task>         S[task][k] for every seen task (the success matrix as it fills)
//   success/average        A_k, their mean
//   drift/<earlier task>   the stage's KL(policy || teacher) on that task's archive (CIDER)
//   stage/env_steps  stage/learner_steps  stage/episodes  stage/interventions  stage/solved
//   stage/distill_updates  (offline: stage/gradient_steps, stage/training_transitions,
//   stage/last_loss, DisCoRL's stage/kl/<task>)
//   stage/wall_seconds  run/wall_seconds   the stage's and the run's time so far
//   stage/completed        k: the stage's last value, the marker that resumes cut at
// Within a stage a tag's steps only increase (a value at a step already written for that tag,
// e.g. a training point and an evaluation point at the same env step, is left out).
//
// Every point is written through to both files as it comes (write(2), nothing kept in a buffer
// between calls; so at least at every evaluation) and every stage end is also fsync'd, so a run
// killed at any moment leaves both files readable up to the last point before the kill.
//
// Resume. run_started(N) (the loop restored N finished stages) opens the folder's files and cuts
// each just after the marker stage/completed = N, dropping what an interrupted stage N+1 had
// written (and a record cut short by the kill); the rerun stage writes it again. So a resumed
// run's files hold exactly one copy of every stage's values, as an uninterrupted run's do
// (steps never repeat). We cut rather than skip the steps already there because a rerun stage
// need not repeat the interrupted one exactly (actor processes make other episodes), and the
// files should describe the run the checkpoints continue. N = 0 (or a first call that is not
// run_started) starts the files over: the run starts over. A folder that holds more than one
// event file is refused (the sink writes one; TensorBoard would show both).

#include "cider/eval/progress.hpp"

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace cider::metrics {

class AppendFile;

// `s` with every character other than A-Z a-z 0-9 _ . - replaced by _ ("_" for an empty `s`).
std::string tag_part(const std::string& s);
// The tag under which a progress point's metric is written (see above); empty: not written.
std::string point_tag(const std::string& source, const std::string& phase, const std::string& metric);
// DIR/<name>-s<seed>, `name` (a run's label or method) made a tag_part.
std::filesystem::path run_folder(const std::filesystem::path& dir, const std::string& name, std::uint64_t seed);

inline constexpr const char* kJsonlFile = "metrics.jsonl";
inline constexpr const char* kEventFilePrefix = "events.out.tfevents.";

class MetricsSink : public ProgressSink {
 public:
  // Nothing is opened before the first call (run_started or another).
  explicit MetricsSink(std::filesystem::path folder);
  ~MetricsSink() override;
  MetricsSink(const MetricsSink&) = delete;
  MetricsSink& operator=(const MetricsSink&) = delete;

  void run_started(std::size_t completed_stages) override;
  void point(const ProgressPoint& p) override;
  void note(const std::string& source, const std::string& text) override;  // notes are text: not written
  void stage(const ProgressStage& s) override;

  const std::filesystem::path& folder() const { return folder_; }
  std::filesystem::path event_file() const;  // empty before the first call
  std::filesystem::path jsonl_file() const { return folder_ / kJsonlFile; }

 private:
  void open(std::size_t completed_stages);
  // One event (and one JSON line per value) at `step`; ProgressMetric::name holds the tag.
  void write(std::int64_t step, std::size_t stage_number, const std::vector<ProgressMetric>& values, bool sync);

  std::filesystem::path folder_;
  std::mutex mutex_;
  std::unique_ptr<AppendFile> events_, jsonl_;
  std::size_t stage_ = 0;  // 0-based stage the next points belong to
  std::map<std::string, long long> last_step_;  // per tag, within stage_
};

}  // namespace cider::metrics

#pragma once
// Where a training loop's progress goes. The loops (OnlineTrainer, ContinualLoop, the
// offline baselines) report values, not text: periodic points with named metrics, and one-line
// notes (a stage begins or ends, a run resumes); the continual loops also say where a run starts
// (run_started: how many stages a resume restored) and hand over each finished stage's numbers
// (stage: the success matrix's new column, the drift on earlier tasks). A ProgressSink decides
// what to do with them: print them, plot them, send them to a lab's dashboard, write them as
// TensorBoard event files (cider::metrics, metrics/). Loops take a ProgressSink* and stay silent
// without one (the default); StreamProgress prints the lines cider_continual shows, ProgressTee
// hands everything to several sinks.

#include "cider/eval/metrics.hpp"

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

namespace cider {

struct ProgressMetric {
  std::string name;
  double value;
};

// One periodic report: `source` is what is being trained (the task, or "<method> <task>"),
// `phase` what the point marks ("train", "eval", or "loss" for an offline loss curve).
struct ProgressPoint {
  std::string source;
  std::string phase;
  long long step = 0;
  long long budget = 0;
  std::vector<ProgressMetric> metrics;  // in display order
  double elapsed_seconds = 0;
  double remaining_seconds = 0;  // an estimate; 0 when unknown
};

// A finished stage of a continual loop (ContinualLoop, the offline sequences).
struct ProgressStage {
  std::size_t stage = 0;   // 0-based
  std::size_t stages = 0;  // in the run
  std::string task;
  std::vector<ProgressMetric> success;  // per seen task 0..stage, named by the task: S[i][stage] (mean over the sets)
  std::vector<ProgressMetric> drift;    // per earlier task, named by the task: the stage's KL(policy || teacher)
                                        // on its archive after training (empty without distillation)
  std::vector<ProgressMetric> metrics;  // the stage's counters: env_steps, learner_steps, solved, ...
  double wall_seconds = 0;      // of this stage
  double run_wall_seconds = 0;  // of stages 0..stage
};

// The part of a ProgressStage every continual loop fills alike, from its results (each with task,
// eval_sets: one vector of set successes per seen task, and wall_seconds) and its tasks (each with
// a name): stage k's index, task, success column and wall times.
template <class Results, class Tasks>
ProgressStage finished_stage(const Results& results, std::size_t k, const Tasks& tasks) {
  ProgressStage p;
  p.stage = k;
  p.stages = tasks.size();
  p.task = results[k].task;
  for (std::size_t i = 0; i < results[k].eval_sets.size(); ++i) p.success.push_back({tasks[i].name, mean_of(results[k].eval_sets[i])});
  p.wall_seconds = results[k].wall_seconds;
  for (std::size_t i = 0; i <= k; ++i) p.run_wall_seconds += results[i].wall_seconds;
  return p;
}

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void point(const ProgressPoint& p) = 0;
  virtual void note(const std::string& source, const std::string& text) = 0;
  // A continual loop's run() starts, `completed_stages` finished stages restored by a resume (0: a
  // run from its first stage). Called before anything else of that run.
  virtual void run_started(std::size_t completed_stages) { (void)completed_stages; }
  // A stage finished: called after its note, before the loop saves the run's progress (so a sink
  // may have seen a stage that a resume then runs again).
  virtual void stage(const ProgressStage& s) { (void)s; }
};

// Hands every call to each of several sinks, in order (null entries are skipped).
class ProgressTee : public ProgressSink {
 public:
  explicit ProgressTee(std::vector<ProgressSink*> sinks) : sinks_(std::move(sinks)) {}
  void point(const ProgressPoint& p) override {
    for (ProgressSink* s : sinks_)
      if (s) s->point(p);
  }
  void note(const std::string& source, const std::string& text) override {
    for (ProgressSink* s : sinks_)
      if (s) s->note(source, text);
  }
  void run_started(std::size_t completed_stages) override {
    for (ProgressSink* s : sinks_)
      if (s) s->run_started(completed_stages);
  }
  void stage(const ProgressStage& st) override {
    for (ProgressSink* s : sinks_)
      if (s) s->stage(st);
  }

 private:
  std::vector<ProgressSink*> sinks_;
};

// Prints every point as one line:
//   [source] phase step 300/1000 | name value name value ... | 12.3 s, <= 28.7 s left
// and every note as "[source] text" (or the text alone when the source is empty).
class StreamProgress : public ProgressSink {
 public:
  explicit StreamProgress(std::ostream& out) : out_(&out) {}

  void point(const ProgressPoint& p) override {
    std::string line = "[" + p.source + "] " + p.phase + " step " + std::to_string(p.step) + "/" + std::to_string(p.budget) + " |";
    for (const ProgressMetric& m : p.metrics) line += " " + m.name + " " + format(m.value);
    line += " | " + fixed1(p.elapsed_seconds) + " s";
    if (p.remaining_seconds > 0) line += ", <= " + fixed1(p.remaining_seconds) + " s left";
    *out_ << line << "\n" << std::flush;
  }
  void note(const std::string& source, const std::string& text) override {
    *out_ << (source.empty() ? "" : "[" + source + "] ") << text << "\n" << std::flush;
  }

  // Integers as integers, the rest with four significant digits.
  static std::string format(double v) {
    char buf[32];
    if (std::isfinite(v) && v == std::round(v) && std::fabs(v) < 1e15) std::snprintf(buf, sizeof buf, "%.0f", v);
    else std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
  }

 private:
  static std::string fixed1(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    return buf;
  }
  std::ostream* out_;
};

}  // namespace cider

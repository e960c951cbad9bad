#pragma once
// Turns the per-stage results of a continual run into a RunReport (eval/report.hpp): the success
// matrix from the evaluation sets, one StageRecord per stage (learning curve with a point at step
// 0 from the previous stage's evaluation of this task when it exists, budget, wall time, env steps,
// interventions, evaluation episodes). make_stage_report is the part shared with other stage
// result types (baselines/offline_report.hpp).

#include "cider/continual/stage_result.hpp"
#include "cider/eval/report.hpp"

namespace cider {

// A report from stage results of any type with the fields eval_sets ([task i <= k][set]) and
// wall_seconds: S, each stage's wall time and the evaluation episodes S cost come from those;
// `record(stage)` gives the rest of the stage's StageRecord (curve, budget, env steps,
// interventions, evaluation episodes spent during training).
template <class Stage, class Record>
RunReport make_stage_report(const std::string& method, const json& config, std::uint64_t seed, const std::vector<std::string>& task_names,
                            const std::vector<Stage>& stages, int eval_sets, int eval_episodes, Record&& record) {
  RunReport r;
  r.method = method;
  r.config = config;
  r.seeds = {seed};
  r.task_names = task_names;
  r.success = SuccessMatrix(int(task_names.size()), EvalProtocol{eval_sets, eval_episodes});
  for (std::size_t k = 0; k < stages.size(); ++k) {
    const Stage& s = stages[k];
    for (std::size_t i = 0; i < s.eval_sets.size(); ++i) r.success.set(int(i), int(k), s.eval_sets[i]);
    StageRecord rec = record(s);
    rec.wall_time_s = s.wall_seconds;
    rec.eval_episodes += std::int64_t(s.eval_sets.size()) * eval_sets * eval_episodes;
    r.stages.push_back(std::move(rec));
  }
  return r;
}

inline RunReport make_run_report(const std::string& method, const json& config, std::uint64_t seed,
                                 const std::vector<std::string>& task_names, const std::vector<StageResult>& stages, int eval_sets,
                                 int eval_episodes, double step_budget) {
  return make_stage_report(method, config, seed, task_names, stages, eval_sets, eval_episodes, [step_budget](const StageResult& s) {
    StageRecord rec;
    for (const EvalPoint& p : s.training.curve) {
      rec.curve.steps.push_back(double(p.env_steps));
      rec.curve.success.push_back(p.success);
    }
    // A stage stops at an episode end, possibly a few steps past its budget.
    rec.step_budget = std::max(step_budget, rec.curve.steps.empty() ? 0.0 : rec.curve.steps.back());
    rec.env_steps = s.training.env_steps;
    rec.interventions = s.training.interventions;
    rec.eval_episodes = s.training.eval_episodes;
    rec.teacher_kl = s.drift;
    if (s.training.restored_best) rec.handed_over_at = s.training.best_at;
    return rec;
  });
}

}  // namespace cider

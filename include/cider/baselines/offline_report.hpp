#pragma once
// The report of an offline baseline run (baselines/offline.hpp): the same RunReport as an online
// run's, so that summaries put both side by side. The stages have no environment interaction:
// no learning curve, no env steps, no interventions; their evaluation episodes are those of the
// success matrix. The training details (gradient steps, loss curve, method metrics) that a
// RunReport has no field for are in offline_stages_json().

#include "cider/baselines/offline.hpp"
#include "cider/continual/continual_report.hpp"

namespace cider {

inline RunReport make_run_report(const std::string& method, const json& config, std::uint64_t seed,
                                 const std::vector<std::string>& task_names, const std::vector<OfflineStageResult>& stages, int eval_sets,
                                 int eval_episodes) {
  return make_stage_report(method, config, seed, task_names, stages, eval_sets, eval_episodes,
                           [](const OfflineStageResult&) { return StageRecord{}; });
}

// {"stages": [{"task", "gradient_steps", "training_transitions", "loss_curve": {"steps", "loss"},
// "last_loss", "metrics", "wall_seconds"}, ...]}
inline json offline_stages_json(const std::vector<OfflineStageResult>& stages) {
  json out = json::array();
  for (const OfflineStageResult& s : stages) {
    std::vector<long long> steps;
    std::vector<double> loss;
    for (const auto& [n, l] : s.loss_curve) steps.push_back(n), loss.push_back(l);
    out.push_back({{"task", s.task},
                   {"gradient_steps", s.gradient_steps},
                   {"training_transitions", s.training_transitions},
                   {"loss_curve", {{"steps", steps}, {"loss", loss}}},
                   {"last_loss", s.last_loss},
                   {"metrics", s.metrics},
                   {"wall_seconds", s.wall_seconds}});
  }
  return {{"stages", out}};
}

}  // namespace cider

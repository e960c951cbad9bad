// User guide, section 13: evaluation, continual-learning metrics, run reports and summaries.
#include <cider/env/point_reach.hpp>
#include <cider/eval/evaluate.hpp>
#include <cider/eval/report.hpp>
#include <cider/tools/report_figures.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>

using namespace cider;
namespace fs = std::filesystem;

bool near(double a, double b) { return std::abs(a - b) < 1e-9; }

// A 3-task run measured with 2 evaluation sets of 10 episodes per entry; `keep` scales how much
// of an earlier task survives each later stage.
RunReport make_run(const std::string& method, std::uint64_t seed, double keep) {
  RunReport r;
  r.method = method;
  r.seeds = {seed};
  r.config = {{"note", "hand-made for the user guide"}};
  r.task_names = {"reach0", "reach1", "reach2"};
  r.success = SuccessMatrix(3, EvalProtocol{/*sets=*/2, /*episodes_per_set=*/10});
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i <= k; ++i) {
      const int n = int(std::lround(10 * std::pow(keep, k - i)));
      r.success.set_counts(i, k, {n, std::max(n - 1, 0)});  // successes per set
    }
  for (int k = 0; k < 3; ++k) {
    StageRecord s;
    s.curve = {{0, 250, 500, 750}, {0.0, 0.4, 0.9, 1.0}};  // evaluations during the stage
    s.step_budget = 1000;
    s.env_steps = 760;
    s.interventions = 40;
    s.eval_episodes = 4 * 20;
    r.stages.push_back(s);
  }
  return r;
}

int main() {
  // evaluate(): success rate of any act(observation) -> action over seeded episodes, operator detached.
  PointReach env(point_reach_task(1, 3));
  const auto controller = [&env](const Observation&) {  // a scripted controller that knows the goal
    const Eigen::Vector2d to_goal = (env.goal() - env.position()) / env.config().step_size;
    return Vector(to_goal.cast<float>().cwiseMax(-1.f).cwiseMin(1.f));
  };
  const EvalResult e = evaluate(env, controller, /*episodes=*/20, /*seed=*/1);
  const std::vector<double> sets = evaluation_sets(env, controller, /*sets=*/3, /*episodes=*/10, /*seed=*/1, /*task=*/1);
  std::printf("evaluate: %d/%d successes, mean return %.2f, mean length %.1f; 3 sets: %.2f %.2f %.2f\n", e.successes, e.episodes,
              e.mean_return, e.mean_length, sets[0], sets[1], sets[2]);

  // The success matrix and its metrics.
  const RunReport cider = make_run("cider", 1, 1.0), finetune = make_run("finetune", 1, 0.5);
  const SuccessMatrix& S = finetune.success;
  std::printf("finetune: A_k = %.3f %.3f %.3f, forgetting %.3f %.3f\n", S.stage_average(0), S.stage_average(1),
              S.stage_average(2), S.forgetting(0), S.forgetting(1));
  const LiberoMetrics libero = libero_metrics(S);  // FWT from the diagonal (no learning curves given)
  const ConfidenceInterval ci = bootstrap_mean_ci(S.stage_average_sets(2));  // over the evaluation sets
  std::printf("LIBERO FWT %.3f NBT %.3f AUC %.3f; A_T %.3f, 95%% interval [%.3f, %.3f]\n", libero.fwt, libero.nbt, libero.auc,
              S.final_average(), ci.lower, ci.upper);

  // Learning curves: normalised area, steps to a threshold, forward transfer against a reference.
  const LearningCurve& curve = finetune.stages[0].curve;
  const LearningCurve reference{{0, 500, 1000}, {0.0, 0.5, 1.0}};  // the task learned from scratch
  const double auc = normalized_auc(curve, 1000), ft = forward_transfer(curve, reference, 1000);
  std::printf("AUC %.3f, 90%% after %.0f steps, forward transfer %.3f\n", auc, steps_to_threshold(curve, 0.9), ft);

  // A report on disk (report.json + 3 SVGs), read back; then two methods side by side.
  write_report(finetune, "report_finetune");
  const RunReport back = read_report("report_finetune");
  const json summary = summarize({cider, back});
  write_summary(summary, "summary");  // summary.json, summary.md, summary.svg
  const std::string md = summary_markdown(summary);
  std::printf("%s", md.substr(0, md.find("\n###")).c_str());

  // The pictures one at a time, e.g. for a dashboard.
  svg::write_svg_file("heatmap.svg", svg::success_matrix_heatmap(S, finetune.task_names));

  const bool metrics_ok = near(S.stage_average(1), (0.45 + 0.95) / 2) && near(S.forgetting(0), 0.95 - 0.25) && near(auc, 0.7) &&
                          near(ft, 0.4) && steps_to_threshold(curve, 0.9) == 500 && ci.lower <= S.final_average() &&
                          S.final_average() <= ci.upper;
  const bool files_ok = back.success.sets(0, 2) == S.sets(0, 2) && summary.at("methods").size() == 2 &&
                        fs::exists("report_finetune/success_matrix.svg") && fs::exists("summary/summary.md");
  const bool ok = e.success_rate() == 1.0 && sets.size() == 3 && metrics_ok && files_ok;
  return ok ? 0 : 1;
}

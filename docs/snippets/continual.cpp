// User guide, section 11: CIDER in the continual stage loop over two conflicting PointReach tasks, resumed.
#include <cider/continual/continual_config_json.hpp>
#include <cider/continual/continual_loop.hpp>
#include <cider/continual/continual_report.hpp>
#include <cider/continual/methods.hpp>
#include <cider/tools/report_figures.hpp>
#include <cider/testing/point_reach_tasks.hpp>

#include <cstdio>
#include <filesystem>

using namespace cider;
namespace fs = std::filesystem;

int main() {
  const std::uint64_t seed = 3;
  const fs::path run_dir = "runs/cider";
  fs::remove_all(run_dir);  // start fresh

  // The paper's settings, overridden from JSON (as `cider_continual --config` does); unknown fields throw.
  const ContinualConfig config = continual_config_from_json(json::parse(R"({
    "rlpd":    {"batch_size": 128, "target_entropy": -1.0,
                "model": {"trunk_features": 64, "actor": {"hidden": [64, 64]}, "critic": {"hidden": [64, 64]}}},
    "trainer": {"max_env_steps": 1500, "eval_interval": 250, "eval_episodes": 10, "log_interval": 0},
    "archive": {"capacity": 1000},
    "eval_sets": 2, "eval_episodes": 10
  })"));
  TeacherDistillationConfig distillation;  // the method's own settings: the paper's, with batches of 128
  distillation.batch = 128;

  PointReachTasks reach(2);  // owns the envs and operators: must outlive the runs
  std::vector<StageResult> straight;
  {
    // Only the first task: as if the run had stopped after stage 0 (stages are 0-based, as in StageResult).
    ContinualLoop<float> method({reach.tasks()[0]}, methods::cider<float>(distillation), config, seed, run_dir, /*log=*/nullptr);
    method.run();
  }
  {
    ContinualLoop<float> method(reach.tasks(), methods::cider<float>(distillation), config, seed, run_dir, nullptr);
    StageHooks<float> hooks;
    hooks.after_training = [](ContinualLoop<float>& m, std::size_t k, OnlineTrainer<float>& trainer) {
      std::printf("stage %zu trained: %lld env steps, online buffer %lld, %zu earlier archives\n", k,
                  trainer.state().env_steps, (long long)trainer.online().size(), m.archives().size());
    };
    method.set_hooks(hooks);
    straight = method.run();  // resumes: stage 0 is read back, only stage 1 is trained
    if (straight.size() != 2 || method.archives().size() != 2) return 1;
    if (straight[0].retention_updates != 0 || straight[1].retention_updates == 0) return 1;  // nothing to distil in stage 0
    if (straight[1].drift.size() != 1) return 1;  // stage 1's drift from its teacher on task 0's archive
  }
  for (std::size_t k = 0; k < straight.size(); ++k) {
    const StageResult& r = straight[k];
    std::printf("stage %zu (%s): solved %s after %lld env steps, %lld distillation updates; success:", k, r.task.c_str(),
                r.training.solved ? "yes" : "no", r.training.env_steps, r.retention_updates);
    for (const std::vector<double>& sets : r.eval_sets) std::printf(" %.2f", mean_of(sets));
    std::printf("\n");
  }

  // Everything a finished run needs is on disk: a new object on the same directory trains nothing.
  ContinualLoop<float> again(reach.tasks(), methods::cider<float>(distillation), config, seed, run_dir, nullptr);
  const std::vector<StageResult>& loaded = again.run();
  if (loaded.size() != 2 || loaded[1].eval_sets != straight[1].eval_sets) return 1;
  for (const char* part : {"learner/manifest.json", "archives/00-reach0/state.npy", "archives/01-reach1/manifest.json",
                           "teacher_cache/manifest.json"})
    if (!fs::exists(run_dir / part)) return 1;

  // The run's report: report.json and three SVG pictures (section 13).
  json recorded = to_json(config);
  recorded.update(write_fields(distillation));
  const RunReport report = make_run_report("cider", recorded, seed, {"reach0", "reach1"}, loaded, config.eval_sets,
                                           config.eval_episodes, double(config.trainer.max_env_steps));
  write_report(report, run_dir);
  std::printf("A_1 %.2f, A_2 %.2f, forgetting of reach0 %.2f\n", report.success.stage_average(0), report.success.stage_average(1),
              report.success.forgetting(0));
  return report.success.completed_stages() == 2 && fs::exists(run_dir / "report.json") ? 0 : 1;
}

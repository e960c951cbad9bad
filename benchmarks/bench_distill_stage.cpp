// The distillation update as the continual loop runs it: ContinualLoop::retention_update()
// inside stage 2 of a CIDER run on two PointReach tasks (paper networks, distillation batch 256),
// through whatever the loop calls (today the RetentionObjective, TeacherDistillation). For a
// side-by-side with an older tree (docs/performance.md), build that tree's copy of this file: the
// same measurement through the API it had (InteractiveDistillation::distill_update before the
// continual layer, issue 33).
//   bench_distill_stage [updates per repetition = 2000] [repetitions = 7]
#include "cider/continual/continual_loop.hpp"
#include "cider/continual/methods.hpp"
#include "cider/env/point_reach.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>
#include <vector>

using namespace cider;

int main(int argc, char** argv) {
  const int updates = argc > 1 ? std::atoi(argv[1]) : 2000;
  const int repetitions = argc > 2 ? std::atoi(argv[2]) : 7;
  if (updates < 1 || repetitions < 1) {
    std::fprintf(stderr, "usage: bench_distill_stage [updates >= 1] [repetitions >= 1]\n");
    return 2;
  }
  PointReach env0{point_reach_task(0, 2)}, env1{point_reach_task(1, 2)};
  PointReachOperator op0{env0, 100}, op1{env1, 100};
  ContinualConfig cfg;  // the paper's networks
  const TeacherDistillationConfig distillation;  // the paper's distillation batch
  cfg.trainer.max_env_steps = 400;
  cfg.trainer.demonstrations = 2;
  cfg.trainer.eval_interval = 0;
  cfg.trainer.log_interval = 0;
  cfg.trainer.online_capacity = 5000;
  cfg.trainer.demo_capacity = 5000;
  cfg.eval_sets = 1;
  cfg.eval_episodes = 1;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("bench_distill_stage_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::vector<double> per_update_us;
  double sink = 0;
  {
    ContinualLoop<float> run({{"reach0", &env0, &op0}, {"reach1", &env1, &op1}}, methods::cider<float>(distillation), cfg, 1, dir, nullptr);
    StageHooks<float> hooks;
    hooks.before_stage = [&](ContinualLoop<float>& m, std::size_t stage) {
      if (stage != 1) return;
      for (int i = 0; i < 200; ++i) sink += m.retention_update();  // warm-up: the tape's and Adam's buffers
      for (int r = 0; r < repetitions; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        for (int i = 0; i < updates; ++i) sink += m.retention_update();
        per_update_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / updates);
      }
    };
    run.set_hooks(hooks);
    run.run();
  }
  std::filesystem::remove_all(dir);
  std::vector<double> sorted = per_update_us;
  std::sort(sorted.begin(), sorted.end());
  std::printf("distill_update (stage 2, batch %d): median %.2f us, min %.2f us, max %.2f us over %d x %d updates (loss sum %.3g)\n",
              distillation.batch, sorted[sorted.size() / 2], sorted.front(), sorted.back(), repetitions, updates, sink);
  return 0;
}

// User guide, section 11: a method of one's own, written as the library's are (methods::cider): a
// retention loss of the DistillationBatch and a function composing the parts, over a resumable
// three-task PointReach sequence.
#include <cider/continual/continual_config_json.hpp>
#include <cider/continual/continual_loop.hpp>
#include <cider/continual/methods.hpp>
#include <cider/testing/point_reach_tasks.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

namespace my {
using namespace cider;

// KL(student || teacher) between the squashed (tanh) policies, which equals the KL between the
// pre-tanh Gaussians, each earlier task weighted by its name.
template <class T>
Var<T> weighted_kl(const DistillationBatch<T>& b, const std::map<std::string, T>& weight) {
  const Var<T> kl = gaussian_kl(b.student.mean, b.student.log_std, b.teacher_mean, b.teacher_log_std);  // 1 x batch
  return mean(mul(kl, b.by_task([&](const std::string& task) { return weight.at(task); })));
}

// CIDER with that loss: the teacher, its cache, the task-balanced batches and the stream's
// settings (config) stay TeacherDistillation's.
template <class T>
ContinualMethod<T> weighted_cider(TeacherDistillationConfig config, std::map<std::string, T> weight) {
  return methods::cider<T>(config, [weight](const DistillationBatch<T>& b) { return weighted_kl(b, weight); });
}

}  // namespace my

int main() {
  using namespace cider;
  const ContinualConfig config = continual_config_from_json(json::parse(R"({
    "rlpd": {"batch_size": 64, "target_entropy": -1.0, "model": {"trunk_features": 32, "actor": {"hidden": [32, 32]}, "critic": {"hidden": [32, 32]}}},
    "trainer": {"max_env_steps": 1200, "eval_interval": 300, "eval_episodes": 10, "log_interval": 0},
    "archive": {"capacity": 800}, "eval_sets": 2, "eval_episodes": 10
  })"));
  TeacherDistillationConfig distillation;
  distillation.batch = 64;
  const std::map<std::string, float> weight{{"reach0", 2.0f}, {"reach1", 1.0f}};  // the older a task, the more it counts
  PointReachTasks reach(3);
  const std::filesystem::path run_dir = "runs/weighted_kl";
  std::filesystem::remove_all(run_dir);
  {
    // Stopped after two stages, as a crash would leave it...
    ContinualLoop<float> two({reach.tasks()[0], reach.tasks()[1]}, my::weighted_cider(distillation, weight), config, 5, run_dir, nullptr);
    two.run();
  }
  // ...and resumed by a new object: stages 0 and 1 are read back, only stage 2 trains.
  ContinualLoop<float> method(reach.tasks(), my::weighted_cider(distillation, weight), config, 5, run_dir, nullptr);
  const std::vector<StageResult>& results = method.run();
  for (const StageResult& r : results) {
    std::printf("%s: %lld retention updates, final loss %.4f, drift from the teacher:", r.task.c_str(), r.retention_updates,
                r.last_retention_loss);
    for (double kl : r.drift) std::printf(" %.4f", kl);
    std::printf("\n");
  }
  const bool ok = results.size() == 3 && results[0].retention_updates == 0 && results[2].retention_updates > 0 &&
                  results[2].drift.size() == 2 && std::isfinite(results[2].last_retention_loss);
  return ok ? 0 : 1;
}

// User guide, section 11: a new retention objective plugged into the stage loop, over a resumable
// three-task PointReach sequence.
#include <cider/algo/continual_config_json.hpp>
#include <cider/testing/point_reach_tasks.hpp>

#include <cstdio>
#include <filesystem>

using namespace cider;

// KL(student || teacher) between the squashed (tanh) policies, which equals the KL between the
// pre-tanh Gaussians, each earlier task weighted: here the older a task, the more it counts.
class WeightedKL : public TeacherDistillation<float> {
 public:
  explicit WeightedKL(std::vector<float> weights) : TeacherDistillation<float>(DistillLoss::ReverseKL), weights_(std::move(weights)) {}

 protected:
  Var<float> batch_loss(const GaussianParams<float>& s, Var<float> mean, Var<float> log_std, const std::vector<int>& task) override {
    column_weight_.resize(1, Eigen::Index(task.size()));
    for (std::size_t j = 0; j < task.size(); ++j) column_weight_(0, Eigen::Index(j)) = weights_.at(std::size_t(task[j]));
    const Var<float> kl = gaussian_kl(s.mean, s.log_std, mean, log_std);  // 1 x batch
    return cider::mean(mul(kl, mean.tape->view(column_weight_)));
  }

 private:
  std::vector<float> weights_;
  Matrix<float> column_weight_;
};

int main() {
  const ContinualConfig config = continual_config_from_json(json::parse(R"({
    "rlpd": {"batch_size": 64, "target_entropy": -1.0, "model": {"trunk_features": 32, "actor": {"hidden": [32, 32]}, "critic": {"hidden": [32, 32]}}},
    "trainer": {"max_env_steps": 1200, "eval_interval": 300, "eval_episodes": 10, "log_interval": 0},
    "archive": {"capacity": 800}, "distill_batch": 64, "eval_sets": 2, "eval_episodes": 10
  })"));
  auto compose = [] {
    ContinualMethod<float> m;
    m.retention = std::make_shared<WeightedKL>(std::vector<float>{2.0f, 1.0f});
    return m;
  };
  PointReachTasks reach(3);
  const std::filesystem::path run_dir = "runs/weighted_kl";
  std::filesystem::remove_all(run_dir);
  {
    // Stopped after two stages, as a crash would leave it...
    InteractiveDistillation<float> two({reach.tasks()[0], reach.tasks()[1]}, compose(), config, 5, run_dir, nullptr);
    two.run();
  }
  // ...and resumed by a new object: stages 0 and 1 are read back, only stage 2 trains.
  InteractiveDistillation<float> method(reach.tasks(), compose(), config, 5, run_dir, nullptr);
  const std::vector<StageResult>& results = method.run();
  for (const StageResult& r : results) {
    std::printf("%s: %lld distillation updates, final loss %.4f, drift from the teacher:", r.task.c_str(), r.distill_updates,
                r.last_distill_loss);
    for (double kl : r.teacher_kl) std::printf(" %.4f", kl);
    std::printf("\n");
  }
  const bool ok = results.size() == 3 && results[0].distill_updates == 0 && results[2].distill_updates > 0 &&
                  results[2].teacher_kl.size() == 2 && std::isfinite(results[2].last_distill_loss);
  return ok ? 0 : 1;
}

#pragma once
// What one stage of the continual loop produced, and its field list. The JSON names are those
// of the run directory's progress (learner/manifest.json) and of the Python module's stage dicts,
// which predate the neutral C++ names: a retention update was a "distillation update" and the
// drift a "teacher KL".

#include "cider/algo/online_trainer.hpp"

#include <string>
#include <vector>

namespace cider {

struct StageResult {
  std::string task;
  TrainerState training;
  std::vector<std::vector<double>> eval_sets;  // [task i <= k][set]: success rates
  long long retention_updates = 0;             // of the method's retention objective, if any
  double last_retention_loss = 0;
  std::vector<double> drift;  // [task i < k]: the retention objective's drift on task i after training (CIDER: mean KL(policy || teacher) on archive i)
  double wall_seconds = 0;

  template <class Self, class Visit>
  static void fields(Self& s, Visit& v) {
    v.value("task", s.task);
    v.value("training", s.training);
    v.value("eval_sets", s.eval_sets);
    v.value("distill_updates", s.retention_updates);
    v.value("last_distill_loss", s.last_retention_loss);
    v.optional("teacher_kl", s.drift);
    v.value("wall_seconds", s.wall_seconds);
  }
};

}  // namespace cider

#pragma once
// One distillation update of a student: a batch of archived states drawn by a TaskSampler, the
// teacher's cached outputs on them, the distillation loss, backward, one step of the student's
// optimiser. CIDER's retention stream (InteractiveDistillation) and DisCoRL's offline
// consolidation both run it; it keeps its buffers between calls.

#include "cider/algo/actor_critic.hpp"
#include "cider/data/observation_batch.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/data/teacher_cache.hpp"
#include "cider/losses/distill.hpp"
#include "cider/optim/adam.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

template <class T>
class DistillationStep {
 public:
  // states[i] are the archived states of task i and teacher[i] the teacher's outputs on them, column
  // for column; the sampler draws (task, index) pairs among them (a task beyond either list is an
  // error). Returns the batch's loss.
  double update(ActorCritic<T>& student, Adam<T>& adam, GroupMask mask, DistillLoss loss, TaskSampler& sampler,
                const std::vector<Archive>& states, const std::vector<typename TeacherCache<T>::Task>& teacher, Eigen::Index batch) {
    batch_.resize(states.at(0).transitions.spec(), batch);
    mean_.resize(student.action_dim(), batch);
    log_std_.resize(student.action_dim(), batch);
    for (Eigen::Index j = 0; j < batch; ++j) {
      const TaskSampler::Draw d = sampler.draw();
      const auto task = std::size_t(d.task);
      const auto i = Eigen::Index(d.index);
      if (task >= states.size() || task >= teacher.size())
        throw std::invalid_argument("DistillationStep: the sampler drew task " + std::to_string(task) + " of " + std::to_string(states.size()) +
                                    " archives and " + std::to_string(teacher.size()) + " sets of teacher outputs");
      batch_.set(states[task].transitions, j, i);
      mean_.col(j) = teacher[task].mean.col(i);
      log_std_.col(j) = teacher[task].log_std.col(i);
    }
    tape_.reset(mask);
    const Var<T> z = batch_.features(tape_, student.encoder, student.store);
    const Var<T> l = distill_loss(loss, student.policy.forward(tape_, student.store, z), tape_.view(mean_.data(), mean_.rows(), mean_.cols()),
                                  tape_.view(log_std_.data(), log_std_.rows(), log_std_.cols()));
    tape_.backward(l);
    adam.step(student.store);
    return double(l.value()(0, 0));
  }

 private:
  ObservationBatch<T> batch_;
  Matrix<T> mean_, log_std_;
  Tape<T> tape_;
};

}  // namespace cider

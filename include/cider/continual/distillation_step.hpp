#pragma once
// One distillation update of a student: a batch of archived states drawn by a TaskSampler, the
// teacher's cached outputs on them, the distillation loss, backward, one step of the student's
// optimiser. CIDER's retention objective (TeacherDistillation) and DisCoRL's offline
// consolidation both run it; it keeps its buffers between calls. batch_loss() is the update
// without its optimiser step, for a caller that owns the tape and the loss; the loss sees the
// drawn batch as a DistillationBatch.

#include "cider/algo/actor_critic.hpp"
#include "cider/algo/observation_batch.hpp"
#include "cider/algo/teacher_cache.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/losses/distill.hpp"
#include "cider/optim/adam.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

// One drawn batch, as a distillation loss sees it: valid during the loss's call.
template <class T>
struct DistillationBatch {
  Tape<T>& tape;
  GaussianParams<T> student;             // the student's pre-tanh Gaussian on the drawn states
  Var<T> teacher_mean, teacher_log_std;  // the teacher's outputs on them (action_dim x batch)
  const std::vector<Archive>& archives;  // where the states come from ...
  const std::vector<int>& column_archive;  // ... column j from archives[column_archive[j]]

  // The name of column j's task.
  const std::string& task(std::size_t j) const { return archives[std::size_t(column_archive[j])].task; }
  // A 1 x batch constant on the tape: value_of(name of column j's task) in column j (e.g. a weight per task).
  template <class ValueOf>
  Var<T> by_task(ValueOf&& value_of) const {
    Matrix<T> row(1, Eigen::Index(column_archive.size()));
    for (std::size_t j = 0; j < column_archive.size(); ++j) row(0, Eigen::Index(j)) = T(value_of(task(j)));
    return tape.constant(row);
  }
};

// The configured loss of the batch's student against its teacher.
template <class T>
Var<T> distill_loss(DistillLoss kind, const DistillationBatch<T>& b) {
  return distill_loss(kind, b.student, b.teacher_mean, b.teacher_log_std);
}

template <class T>
class DistillationStep {
 public:
  // states[i] are the archived states of task i and teacher[i] the teacher's outputs on them, column
  // for column; the sampler draws (task, index) pairs among them (a task beyond either list is an
  // error). Returns the batch's loss.
  double update(ActorCritic<T>& student, Adam<T>& adam, GroupMask mask, DistillLoss loss, TaskSampler& sampler,
                const std::vector<Archive>& states, const std::vector<typename TeacherCache<T>::Task>& teacher, Eigen::Index batch) {
    tape_.reset(mask);
    const Var<T> l = batch_loss(tape_, student, sampler, states, teacher, batch,
                                [loss](const DistillationBatch<T>& b) { return distill_loss(loss, b); });
    tape_.backward(l);
    adam.step(student.store);
    return double(l.value()(0, 0));
  }

  // The loss on one drawn batch, built on `tape`: loss_of(const DistillationBatch<T>&) -> 1x1.
  template <class LossOf>
  Var<T> batch_loss(Tape<T>& tape, ActorCritic<T>& student, TaskSampler& sampler, const std::vector<Archive>& states,
                    const std::vector<typename TeacherCache<T>::Task>& teacher, Eigen::Index batch, LossOf&& loss_of) {
    batch_.resize(states.at(0).transitions.spec(), batch);
    mean_.resize(student.action_dim(), batch);
    log_std_.resize(student.action_dim(), batch);
    column_task_.resize(std::size_t(batch));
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
      column_task_[std::size_t(j)] = int(task);
    }
    const Var<T> z = batch_.features(tape, student.encoder, student.store);
    const GaussianParams<T> outputs = student.policy.forward(tape, student.store, z);
    return loss_of(DistillationBatch<T>{tape, outputs, tape.view(mean_.data(), mean_.rows(), mean_.cols()),
                                        tape.view(log_std_.data(), log_std_.rows(), log_std_.cols()), states, column_task_});
  }

 private:
  ObservationBatch<T> batch_;
  Matrix<T> mean_, log_std_;
  std::vector<int> column_task_;
  Tape<T> tape_;
};

}  // namespace cider

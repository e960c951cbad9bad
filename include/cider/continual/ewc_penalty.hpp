#pragma once
// Elastic Weight Consolidation on one parameter group of the policy (the actor head).
//
// fisher_diagonal() estimates the diagonal Fisher of log pi from `minibatches` minibatches of
// `batch` states drawn uniformly from the union of a task's buffers:
//   F = (1/M) sum_m g_m (.) g_m,   g_m = d/dtheta [ (1/B) sum_b log pi(a_b | s_b) ],
// with a_b ~ pi(.|s_b) drawn afresh from the current policy and then held fixed (so g_m is the
// score of the minibatch; the tanh log-det does not depend on theta and drops out). Because the
// actions are the policy's own, E[score] = 0 and this estimator is about 1/B times the
// per-sample Fisher (1/N) sum_n (d log pi(a_n|s_n) / dtheta)^2. The encoder's features are
// constants: only the named group is differentiated.
//
// EwcPenalty keeps (F_t, theta*_t) per finished task and stands for
//   P(theta) = lambda / |theta| * sum_t sum_i F_t,i (theta_i - theta*_t,i)^2,
// |theta| the number of parameters in the group. It is applied in closed form as a gradient
// hook (Rlpd::set_actor_gradient_hook): grad += 2 lambda / |theta| * sum_t F_t (theta - theta*_t).

#include "cider/data/checkpoint.hpp"
#include "cider/algo/observation_batch.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/core/config_fields.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"
#include "cider/routing/gradient_router.hpp"

#include <filesystem>
#include <functional>
#include <random>

namespace cider {

struct FisherConfig {
  int minibatches = 1000;
  int batch = 256;

  // The ranges, also used where the fields appear under other names ("fisher_batch").
  static constexpr Range kMinibatches = Range::closed(1, 1e7);
  static constexpr Range kBatch = Range::closed(1, kMaxBatch);

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("minibatches", c.minibatches, kMinibatches);
    v.number("batch", c.batch, kBatch);
  }
  void validate(const std::string& where = "FisherConfig") const { check_config(*this, where); }
};

template <class T>
VectorX<T> fisher_diagonal(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, ParamStore<T>& store, int group,
                           const std::vector<const ReplayBuffer*>& data, const FisherConfig& config, std::uint64_t seed) {
  config.validate();
  std::vector<const ReplayBuffer*> sources;
  std::vector<long long> sizes;
  for (const ReplayBuffer* b : data)
    if (b && !b->empty()) {
      sources.push_back(b);
      sizes.push_back(b->size());
    }
  if (sources.empty()) throw std::invalid_argument("fisher_diagonal: no transitions to estimate the Fisher from");
  const ObservationSpec& spec = sources[0]->spec();
  TaskSampler sampler(sizes, TaskSampling::Proportional, seed);
  std::normal_distribution<double> normal;

  const Eigen::Index n = config.batch, dims = policy.action_dim();
  ObservationBatch<T> batch;
  batch.resize(spec, n);
  Matrix<T> u(dims, n);

  VectorX<T>& grads = store.grads(group);
  const VectorX<T> saved_grads = grads;  // the caller's pending gradients survive the estimate
  VectorX<T> fisher = VectorX<T>::Zero(grads.size());
  GroupMask mask;
  mask.allow(group);
  Tape<T> tape;
  for (int m = 0; m < config.minibatches; ++m) {
    for (Eigen::Index j = 0; j < n; ++j) {
      const TaskSampler::Draw d = sampler.draw();
      batch.set(*sources[std::size_t(d.task)], j, Eigen::Index(d.index));
    }
    tape.reset(mask);
    const Var<T> z = batch.features(tape, encoder, store);
    const GaussianParams<T> p = policy.forward(tape, store, z);
    const auto mu = p.mean.value().array();
    const auto sigma = p.log_std.value().array().exp();
    for (Eigen::Index i = 0; i < u.size(); ++i) u(i) = mu(i) + sigma(i) * T(normal(sampler.rng()));
    grads.setZero();
    tape.backward(mean(gaussian_log_prob(p.mean, p.log_std, tape.view(u.data(), dims, n))));
    fisher.array() += grads.array().square();
  }
  grads = saved_grads;
  return fisher / T(config.minibatches);
}

template <class T>
class EwcPenalty {
 public:
  explicit EwcPenalty(double lambda = 1.0) : lambda_(lambda) {
    if (!(lambda >= 0)) throw std::invalid_argument("EwcPenalty: lambda must be non-negative");
  }

  // Consolidates a finished task: its Fisher diagonal and the parameters it ended with.
  void add_task(VectorX<T> fisher, VectorX<T> anchor) {
    if (fisher.size() == 0 || fisher.size() != anchor.size())
      throw std::invalid_argument("EwcPenalty: Fisher has " + std::to_string(fisher.size()) + " entries and the anchor " +
                                  std::to_string(anchor.size()) + " (need equal, non-zero sizes)");
    if (!tasks_.empty() && fisher.size() != parameters())
      throw std::invalid_argument("EwcPenalty: task has " + std::to_string(fisher.size()) + " parameters, earlier tasks " +
                                  std::to_string(parameters()));
    if (!fisher.allFinite() || !anchor.allFinite() || (fisher.array() < T(0)).any())
      throw std::invalid_argument("EwcPenalty: Fisher must be finite and non-negative, the anchor finite");
    tasks_.push_back({std::move(fisher), std::move(anchor)});
  }

  double value(const VectorX<T>& theta) const {
    double sum = 0;
    for (const Task& t : tasks_) sum += double((t.fisher.array() * (check(theta) - t.anchor).array().square()).sum());
    return tasks_.empty() ? 0.0 : lambda_ / double(parameters()) * sum;
  }

  void add_gradient(const VectorX<T>& theta, VectorX<T>& grad) const {
    if (tasks_.empty()) return;
    check(theta);
    if (grad.size() != theta.size()) throw std::invalid_argument("EwcPenalty: gradient and parameters differ in size");
    const T c = T(2 * lambda_ / double(parameters()));
    for (const Task& t : tasks_) grad.array() += c * t.fisher.array() * (theta - t.anchor).array();
  }

  // A hook for Rlpd::set_actor_gradient_hook acting on `group`; it records the penalty value
  // (last_value()). The penalty must outlive the learner's use of the hook.
  std::function<void(ParamStore<T>&)> gradient_hook(std::string group = groups::actor) {
    return [this, group](ParamStore<T>& store) {
      const int g = store.require_group(group);
      add_gradient(store.values(g), store.grads(g));
      last_value_ = value(store.values(g));
    };
  }

  std::size_t tasks() const { return tasks_.size(); }
  Eigen::Index parameters() const { return tasks_.empty() ? 0 : tasks_.front().fisher.size(); }
  double lambda() const { return lambda_; }
  double last_value() const { return last_value_; }
  const VectorX<T>& fisher(std::size_t t) const { return tasks_.at(t).fisher; }
  const VectorX<T>& anchor(std::size_t t) const { return tasks_.at(t).anchor; }
  // Keeps the first n tasks (a resumed run drops what a later, unfinished stage added).
  void truncate(std::size_t n) {
    if (n < tasks_.size()) tasks_.resize(n);
  }

  void save(const std::filesystem::path& dir) const {
    CheckpointWriter w(dir);
    for (std::size_t t = 0; t < tasks_.size(); ++t) {
      w.add_matrix("task" + std::to_string(t) + "/fisher", tasks_[t].fisher);
      w.add_matrix("task" + std::to_string(t) + "/anchor", tasks_[t].anchor);
    }
    w.meta() = json{{"kind", "cider.ewc_penalty"}, {"lambda", lambda_}, {"tasks", tasks_.size()}};
    w.commit();
  }
  // Replaces the tasks with those saved in dir; the saved lambda must equal this penalty's.
  void load(const std::filesystem::path& dir) {
    const CheckpointReader r(dir);
    const std::string where = (dir / "manifest.json").string() + ": meta";
    if (json_get<std::string>(r.meta(), "kind", where) != "cider.ewc_penalty")
      throw std::runtime_error(where + ": kind is not 'cider.ewc_penalty'");
    if (const double l = json_get<double>(r.meta(), "lambda", where); l != lambda_)
      throw std::runtime_error(where + ": saved with lambda " + std::to_string(l) + ", this penalty has " + std::to_string(lambda_));
    EwcPenalty loaded(lambda_);
    const auto count = json_get<std::size_t>(r.meta(), "tasks", where);
    for (std::size_t t = 0; t < count; ++t) {
      const Matrix<T> f = r.matrix<T>("task" + std::to_string(t) + "/fisher");
      const Matrix<T> a = r.matrix<T>("task" + std::to_string(t) + "/anchor");
      loaded.add_task(Eigen::Map<const VectorX<T>>(f.data(), f.size()), Eigen::Map<const VectorX<T>>(a.data(), a.size()));
    }
    tasks_ = std::move(loaded.tasks_);
  }

 private:
  struct Task {
    VectorX<T> fisher, anchor;
  };
  const VectorX<T>& check(const VectorX<T>& theta) const {
    if (theta.size() != parameters())
      throw std::invalid_argument("EwcPenalty: parameters have " + std::to_string(theta.size()) + " entries, the penalty " +
                                  std::to_string(parameters()));
    return theta;
  }

  double lambda_;
  std::vector<Task> tasks_;
  double last_value_ = 0;
};

}  // namespace cider

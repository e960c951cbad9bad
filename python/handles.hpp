#pragma once
// The objects the Python module hands out, shared by its binding files: an environment taken
// from one of the driver's task suites (examples/continual/suites.hpp, so that Python runs the
// driver's tasks and operators), and an RLPD learner that is owned or borrowed from a stage loop.

#include "suites.hpp"

#include "cider/algo/rlpd.hpp"
#include "cider/nn/policy_runner.hpp"

#include <pybind11/pybind11.h>

#include <functional>
#include <memory>
#include <stdexcept>

namespace cider_python {

// One task of a suite, with its scripted operator. The suite owns both; a handle keeps it alive.
// `operator_enabled` says whether step() consults the operator (the handle sets the env's hook
// before every step, since a stage loop leaves its own choice behind).
class EnvHandle {
 public:
  EnvHandle(std::shared_ptr<Suite> suite, std::size_t index, bool operator_enabled)
      : suite_(std::move(suite)), index_(index), operator_enabled_(operator_enabled) {}

  // Throws std::runtime_error once close() was called.
  cider::Env& env() const {
    if (!suite_) throw std::runtime_error("env '" + name_ + "' is closed: make a new one");
    return *suite_->envs.at(index_);
  }
  cider::Operator* op() const { return (env(), suite_->operators.at(index_).get()); }
  const SuiteInfo& suite_info() const { return (env(), suite_->info); }
  cider::ContinualTask task() const { return {suite_->names.at(index_), &env(), op()}; }
  std::shared_ptr<Suite> suite() const { return suite_; }

  void close() {
    if (suite_) name_ = suite_->names.at(index_);
    suite_.reset();
  }
  bool closed() const { return !suite_; }
  bool operator_enabled() const { return operator_enabled_; }
  void set_operator_enabled(bool on) { operator_enabled_ = on; }
  bool needs_reset = true;

 private:
  std::shared_ptr<Suite> suite_;
  std::size_t index_;
  bool operator_enabled_;
  std::string name_;
};

// An Rlpd learner, either owned or another object's (a stage loop replaces its learner at a
// scratch stage, so a borrowed one is looked up on every use). act() runs a PolicyRunner that is
// rebuilt whenever the learner behind the handle changes.
class LearnerHandle {
 public:
  explicit LearnerHandle(std::unique_ptr<cider::Rlpd<float>> owned) : owned_(std::move(owned)) {
    auto* p = owned_.get();
    get_ = [p]() -> cider::Rlpd<float>& { return *p; };
  }
  explicit LearnerHandle(std::function<cider::Rlpd<float>&()> borrowed) : get_(std::move(borrowed)) {}

  cider::Rlpd<float>& learner() const { return get_(); }

  const cider::VectorX<float>& act(const cider::Observation& obs, bool deterministic) {
    cider::Rlpd<float>& l = learner();
    if (&l != runner_owner_) {
      cider::ActorCritic<float>& m = l.model();
      runner_ = std::make_unique<cider::PolicyRunner<float>>(m.encoder, m.policy, m.store, seed_);
      runner_owner_ = &l;
    }
    return runner_->act(obs, deterministic);
  }
  // The generator of act(deterministic=False).
  void seed(std::uint64_t s) {
    seed_ = s;
    if (runner_) runner_->seed(s);
  }

 private:
  std::unique_ptr<cider::Rlpd<float>> owned_;
  std::function<cider::Rlpd<float>&()> get_;
  std::unique_ptr<cider::PolicyRunner<float>> runner_;
  const cider::Rlpd<float>* runner_owner_ = nullptr;
  std::uint64_t seed_ = 0;
};

// A replay buffer shared by the Python objects that view it (a buffer, an archive).
struct BufferHandle {
  std::shared_ptr<cider::ReplayBuffer> buffer;
  const cider::ReplayBuffer& get() const { return *buffer; }
};

// The binding files, each adding its part of the module.
void bind_envs(pybind11::module_& m);
void bind_learner(pybind11::module_& m);
void bind_continual(pybind11::module_& m);
void bind_data(pybind11::module_& m);

}  // namespace cider_python

#pragma once
// Adam with bias correction over whole parameter groups. One Adam per loss stream: it updates only
// the groups in its mask, keeps (m, v) per group, and zeroes those groups' gradients after a step
// so that the next stream starts from zero.

#include "cider/core/config_fields.hpp"
#include "cider/core/params.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

struct AdamConfig {
  double lr = 3e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;

  // The ranges, also used by the configs that embed an AdamConfig under their own field names.
  static constexpr Range kLr = Range::left_open(0, 1);
  static constexpr Range kBeta = Range::right_open(0, 1);
  static constexpr Range kEps = Range::left_open(0, 1);

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("lr", c.lr, kLr);
    v.number("beta1", c.beta1, kBeta);
    v.number("beta2", c.beta2, kBeta);
    v.number("eps", c.eps, kEps);
  }
  void validate(const std::string& where = "AdamConfig") const { check_config(*this, where); }
};

template <class T>
class Adam {
 public:
  struct GroupState {
    int group;
    VectorX<T> m;
    VectorX<T> v;
  };

  Adam(const ParamStore<T>& store, GroupMask groups, AdamConfig config = {}) : config_(config), mask_(groups) {
    config.validate("Adam");
    for (int g = 0; g < store.num_groups(); ++g)
      if (groups.allows(g)) {
        const auto n = store.values(g).size();
        state_.push_back(GroupState{g, VectorX<T>::Zero(n), VectorX<T>::Zero(n)});
      }
  }

  // One update of every group in the mask from its accumulated gradient, then zero those gradients.
  void step(ParamStore<T>& store) {
    ++steps_;
    const T b1 = T(config_.beta1), b2 = T(config_.beta2);
    const T step_size = T(config_.lr * std::sqrt(1 - std::pow(config_.beta2, steps_)) / (1 - std::pow(config_.beta1, steps_)));
    const T eps_hat = T(config_.eps * std::sqrt(1 - std::pow(config_.beta2, steps_)));
    for (GroupState& s : state_) {
      auto& g = store.grads(s.group);
      auto& w = store.values(s.group);
      if (g.size() != s.m.size())
        throw std::logic_error("Adam: group '" + store.group_at(s.group).name + "' changed size after the optimiser was made");
      s.m = b1 * s.m + (1 - b1) * g;
      s.v = b2 * s.v + (1 - b2) * g.cwiseAbs2();
      w.array() -= step_size * s.m.array() / (s.v.array().sqrt() + eps_hat);
      g.setZero();
    }
  }

  GroupMask mask() const { return mask_; }
  const AdamConfig& config() const { return config_; }
  void set_lr(double lr) {
    AdamConfig changed = config_;
    changed.lr = lr;
    changed.validate("Adam");
    config_ = changed;
  }
  long long steps() const { return steps_; }
  void set_steps(long long s) {
    check_steps(s);
    steps_ = s;
  }

  // The invariants of the state, which step() keeps and a restore checks: a non-negative step
  // count, finite first moments, finite non-negative second moments. `where` names the group.
  static void check_steps(long long steps) {
    if (steps < 0) throw std::invalid_argument("Adam: steps: expected a value >= 0, found " + std::to_string(steps));
  }
  static void check_moments(const VectorX<T>& m, const VectorX<T>& v, const std::string& where) {
    if (!m.allFinite()) throw std::invalid_argument(where + ": the first moment m contains NaN or Inf");
    if (!v.allFinite() || (v.array() < T(0)).any())
      throw std::invalid_argument(where + ": the second moment v must be finite and non-negative, found min " +
                                  std::to_string(double(v.minCoeff())));
  }
  std::vector<GroupState>& state() { return state_; }
  const std::vector<GroupState>& state() const { return state_; }

 private:
  AdamConfig config_;
  GroupMask mask_;
  long long steps_ = 0;
  std::vector<GroupState> state_;
};

}  // namespace cider

#pragma once
// Ensemble of E Q-functions with separate networks, each an MLP on concat(features, action) ending
// in Linear(1); forward() returns the members stacked as (E x batch). The concatenation is never
// built: each member's first layer reads both parts in place (Mlp::forward(x1, x2)).

#include "cider/nn/mlp.hpp"

#include <vector>

namespace cider {

struct CriticConfig {
  int members = 2;
  MlpConfig mlp{{256, 256}, true, Activation::Tanh, 1};
};

template <class T>
class CriticEnsemble {
 public:
  CriticEnsemble() = default;
  CriticEnsemble(ParamStore<T>& store, const std::string& group, int features, int action_dim, CriticConfig config,
                 std::mt19937_64& rng) {
    if (config.members <= 0) throw std::invalid_argument("CriticEnsemble: members must be positive");
    config.mlp.out = 1;
    for (int e = 0; e < config.members; ++e)
      members_.emplace_back(store, group, "q" + std::to_string(e), features + action_dim, config.mlp, rng);
  }

  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> features, Var<T> action) const {
    // When only the action takes a gradient (the actor update), none is computed for the features.
    Var<T> q = members_[0].forward(tape, store, features, action);
    for (std::size_t e = 1; e < members_.size(); ++e) q = concat_rows({q, members_[e].forward(tape, store, features, action)});
    return q;
  }
  int members() const { return static_cast<int>(members_.size()); }

 private:
  std::vector<Mlp<T>> members_;
};

}  // namespace cider

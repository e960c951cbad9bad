#pragma once
// Layer normalisation over the feature axis with a learnable scale (init 1) and bias (init 0).

#include "cider/autodiff/fused.hpp"
#include "cider/core/params.hpp"

#include <string>

namespace cider {

template <class T>
class LayerNorm {
 public:
  LayerNorm() = default;
  LayerNorm(ParamStore<T>& store, const std::string& group, const std::string& name, int features, T eps = T(1e-5))
      : eps_(eps) {
    scale_ = store.add(group, name + ".scale", features, 1);
    bias_ = store.add(group, name + ".bias", features, 1);
    store.value(scale_).setOnes();
  }

  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x) const {
    return layer_norm(x, tape.param(store, scale_), tape.param(store, bias_), eps_);
  }
  // tanh(forward(x)) as one fused node.
  template <class Store>
  Var<T> forward_tanh(Tape<T>& tape, Store& store, Var<T> x) const {
    return layer_norm_tanh(x, tape.param(store, scale_), tape.param(store, bias_), eps_);
  }

 private:
  T eps_ = T(1e-5);
  ParamRef scale_, bias_;
};

}  // namespace cider

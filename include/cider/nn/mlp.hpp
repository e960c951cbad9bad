#pragma once
// Multi-layer perceptron: for each hidden width, Linear -> optional LayerNorm -> activation; then
// an optional output Linear (out = 0 leaves the last hidden layer as the output).

#include "cider/core/config_fields.hpp"
#include "cider/nn/layer_norm.hpp"
#include "cider/nn/linear.hpp"

#include <string>
#include <vector>

namespace cider {

enum class Activation { Tanh, Relu, Identity };

inline Activation activation_from_string(const std::string& s) {
  if (s == "tanh") return Activation::Tanh;
  if (s == "relu") return Activation::Relu;
  if (s == "identity" || s == "none") return Activation::Identity;
  throw std::invalid_argument("activation '" + s + "' is not one of tanh, relu, identity");
}
inline std::string to_string(Activation a) {
  return a == Activation::Tanh ? "tanh" : a == Activation::Relu ? "relu" : "identity";
}

template <class T>
Var<T> activate(Var<T> x, Activation a) {
  switch (a) {
    case Activation::Tanh: return tanh(x);
    case Activation::Relu: return relu(x);
    case Activation::Identity: break;
  }
  return x;
}

struct MlpConfig {
  std::vector<int> hidden{256, 256};
  bool layer_norm = true;
  Activation activation = Activation::Tanh;
  int out = 0;  // set by the network that owns the MLP, not a config field

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("hidden", c.hidden, Range::closed(1, kMaxWidth));
    v.value("layer_norm", c.layer_norm);
    v.value("activation", c.activation);
  }
};

template <class T>
class Mlp {
 public:
  Mlp() = default;
  Mlp(ParamStore<T>& store, const std::string& group, const std::string& name, int in, const MlpConfig& config,
      std::mt19937_64& rng)
      : config_(config), in_(in) {
    int width = in;
    for (std::size_t i = 0; i < config.hidden.size(); ++i) {
      const std::string layer = name + "." + std::to_string(i);
      linears_.emplace_back(store, group, layer + ".linear", width, config.hidden[i], rng);
      if (config.layer_norm) norms_.emplace_back(store, group, layer + ".norm", config.hidden[i]);
      width = config.hidden[i];
    }
    if (config.out > 0) {
      linears_.emplace_back(store, group, name + ".out", width, config.out, rng);
      width = config.out;
    }
    out_ = width;
  }

  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x) const {
    if (linears_.empty()) return x;
    return from_first_linear(tape, store, linears_.front().forward(tape, store, x));
  }
  // forward(concat_rows({x1, x2})) without building the concatenation (the first layer reads both
  // parts), so that no gradient is computed for a part that takes none.
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x1, Var<T> x2) const {
    if (linears_.empty()) return concat_rows({x1, x2});
    return from_first_linear(tape, store, linears_.front().forward(tape, store, x1, x2));
  }

  int in_features() const { return in_; }
  int out_features() const { return out_; }

 private:
  // The rest of the network, given the output x of its first linear layer.
  template <class Store>
  Var<T> from_first_linear(Tape<T>& tape, Store& store, Var<T> x) const {
    if (config_.hidden.empty()) return x;  // the first linear layer was the output layer
    for (std::size_t i = 0; i < config_.hidden.size(); ++i) {
      if (i > 0) x = linears_[i].forward(tape, store, x);
      if (config_.layer_norm && config_.activation == Activation::Tanh) {
        x = norms_[i].forward_tanh(tape, store, x);
        continue;
      }
      if (config_.layer_norm) x = norms_[i].forward(tape, store, x);
      x = activate(x, config_.activation);
    }
    if (config_.out > 0) x = linears_.back().forward(tape, store, x);
    return x;
  }

  MlpConfig config_;
  int in_ = 0, out_ = 0;
  std::vector<Linear<T>> linears_;
  std::vector<LayerNorm<T>> norms_;
};

}  // namespace cider

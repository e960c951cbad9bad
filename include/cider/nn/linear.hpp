#pragma once
// Fully connected layer y = W x + b, W (out x in). Initialisation: W and b uniform in
// [-1/sqrt(in), 1/sqrt(in)] (the common default for linear layers).

#include "cider/autodiff/ops.hpp"
#include "cider/core/params.hpp"

#include <cmath>
#include <random>
#include <string>

namespace cider {

template <class T>
void init_uniform(ParamStore<T>& store, const ParamRef& ref, T bound, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-double(bound), double(bound));
  auto v = store.value(ref);
  for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = T(u(rng));
}

template <class T>
class Linear {
 public:
  Linear() = default;
  Linear(ParamStore<T>& store, const std::string& group, const std::string& name, int in, int out, std::mt19937_64& rng)
      : in_(in), out_(out) {
    if (in <= 0 || out <= 0) throw std::invalid_argument("Linear '" + name + "': sizes must be positive");
    weight_ = store.add(group, name + ".weight", out, in);
    bias_ = store.add(group, name + ".bias", out, 1);
    const T bound = T(1) / std::sqrt(T(in));
    init_uniform(store, weight_, bound, rng);
    init_uniform(store, bias_, bound, rng);
  }

  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x) const {
    return linear(tape.param(store, weight_), x, tape.param(store, bias_));
  }
  // forward(concat_rows({x1, x2})) without the concatenation: the weight's first x1.rows()
  // columns multiply x1, the rest x2.
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x1, Var<T> x2) const {
    return linear_concat(tape.param(store, weight_), x1, x2, tape.param(store, bias_));
  }

  int in_features() const { return in_; }
  int out_features() const { return out_; }
  const ParamRef& weight() const { return weight_; }
  const ParamRef& bias() const { return bias_; }

 private:
  int in_ = 0, out_ = 0;
  ParamRef weight_, bias_;
};

}  // namespace cider

#pragma once
// Behaviour cloning by maximum likelihood under the tanh-squashed Gaussian policy.
//
// squashed_log_prob(p, a) is log pi(a|s) (1 x batch) of given actions a in [-1, 1]: a is clipped
// to +-(1 - 1e-6), u = atanh(a), and log pi = log N(u; mu, sigma) - sum_d log(1 - a_d^2), the
// log-det computed stably from u as 2 (log 2 - u - softplus(-2u)). The actions are data: no
// gradient flows into them. bc_nll is -mean over the batch of that log-probability.

#include "cider/autodiff/fused.hpp"
#include "cider/nn/gaussian_policy.hpp"

namespace cider {

template <class T>
constexpr T kBcActionLimit = T(1) - T(1e-6);

template <class T>
Var<T> squashed_log_prob(const GaussianParams<T>& policy, Var<T> action) {
  ops_detail::require_same_shape(policy.mean, action, "squashed_log_prob");
  Tape<T>& t = *action.tape;
  const T limit = kBcActionLimit<T>;
  const Var<T> u = t.constant(t.value(action).array().cwiseMax(-limit).cwiseMin(limit).atanh().matrix());
  const Var<T> log_det = t.constant(ops_detail::tanh_log_det(t.value(u).array()).colwise().sum().matrix());
  return gaussian_log_prob(policy.mean, policy.log_std, u) - log_det;
}

template <class T>
Var<T> bc_nll(const GaussianParams<T>& policy, Var<T> action) {
  return -mean(squashed_log_prob(policy, action));
}

}  // namespace cider

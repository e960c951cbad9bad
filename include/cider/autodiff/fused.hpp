#pragma once
// Fused operations where one node beats a chain of small ones: layer norm, the tanh-squashed
// Gaussian sample with its log-probability, diagonal-Gaussian log-density and KL divergence, and
// the spatial learned embedding. Distributions are over columns: mean and log-std are
// (action_dim x batch) and densities come out as (1 x batch).

#include "cider/autodiff/ops.hpp"

#include <cmath>

namespace cider {
namespace fused_detail {

template <class T> constexpr T half_log_two_pi() { return T(0.91893853320467274178); }

// Shared by layer_norm and layer_norm_tanh (index[0] = 1: the output went through tanh). On one
// thread, one pass over the columns computes every gradient the inputs take; n.scratch holds the
// current column's gradient before the optional tanh (column 0) and the sums for gamma and beta
// (columns 1, 2). With the tape's pool, part 0 sums gamma's and beta's gradients over every column
// in the same order, and the parts split the columns of the input's gradient (part p's column
// gradient in scratch column 3 + p), so each entry has the bits one thread gives it.
template <class T> void layer_norm_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  const int x = n.inputs[0], gamma = n.inputs[1], beta = n.inputs[2];
  const bool fused_tanh = n.index[0] == 1;
  const bool want_gamma = t.wants_grad(gamma), want_beta = t.wants_grad(beta), want_x = t.wants_grad(x);
  const auto g_in = t.grad_in(n);
  const auto y = t.value(n.id);
  const Matrix<T>& xhat = n.aux;
  const auto gam = t.value(gamma).col(0).array();
  const T inv_d = T(1) / T(n.rows);
  ThreadPool* pool = t.pool();
  const int parts = pool && want_x && n.rows * n.cols >= Tape<T>::kParallelEntries ? int(std::min<Eigen::Index>(pool->threads(), n.cols)) : 1;
  n.scratch.resize(n.rows, 3 + parts);
  auto dgamma = n.scratch.col(1).array();
  auto dbeta = n.scratch.col(2).array();
  dgamma.setZero();
  dbeta.setZero();
  auto column_grad = [&](auto& g, Eigen::Index c) {
    if (fused_tanh) g = g_in.col(c).array() * (T(1) - y.col(c).array().square());
    else g = g_in.col(c).array();
  };
  auto scale_and_bias = [&](auto& g, Eigen::Index c) {
    const auto xh = xhat.col(c).array();
    if (want_gamma) dgamma += g * xh;
    if (want_beta) dbeta += g;
  };
  auto input_grad = [&](Map& dx, bool assign, auto& g, Eigen::Index c) {
    // dx = inv_std * (gg - mean(gg) - xhat * mean(gg * xhat)), with gg = g * gamma.
    const auto xh = xhat.col(c).array();
    const auto gg = g * gam;
    const T m1 = gg.sum() * inv_d;
    const T m2 = (gg * xh).sum() * inv_d;
    const T inv_std = n.aux2(0, c);
    if (assign) dx.col(c).array() = inv_std * (gg - m1 - xh * m2);
    else dx.col(c).array() += inv_std * (gg - m1 - xh * m2);
  };
  auto g0 = n.scratch.col(0).array();
  if (parts == 1) {
    auto pass = [&](Map* dx, bool assign) {
      for (Eigen::Index c = 0; c < n.cols; ++c) {
        column_grad(g0, c);
        scale_and_bias(g0, c);
        if (dx) input_grad(*dx, assign, g0, c);
      }
    };
    if (want_x) t.accumulate_with(x, [&](Map dx, bool assign) { pass(&dx, assign); });
    else pass(nullptr, false);
  } else {
    t.accumulate_with(x, [&](Map dx, bool assign) {
      // Part 0 also sums gamma's and beta's gradients: it takes a quarter of a share of columns.
      const bool sums = want_gamma || want_beta;
      const long long units = 4LL * (parts - 1) + (sums ? 1 : 4);
      pool->run(parts, [&](int p) {
        const long long u0 = p == 0 ? 0 : (sums ? 1 : 4) + 4LL * (p - 1), u1 = p == 0 ? (sums ? 1 : 4) : u0 + 4;
        const Eigen::Index c0 = Eigen::Index(n.cols * u0 / units), c1 = Eigen::Index(n.cols * u1 / units);
        auto g = n.scratch.col(3 + p).array();
        if (p == 0 && sums)
          for (Eigen::Index c = 0; c < n.cols; ++c) {
            column_grad(g0, c);
            scale_and_bias(g0, c);
          }
        for (Eigen::Index c = c0; c < c1; ++c) {
          column_grad(g, c);
          input_grad(dx, assign, g, c);
        }
      });
    });
  }
  if (want_gamma) t.accumulate(gamma, n.scratch.col(1));
  if (want_beta) t.accumulate(beta, n.scratch.col(2));
}

template <class T> void squash_action_bw(Tape<T>& t, Node<T>& n) {
  const auto g = t.grad_in(n).array();
  const auto a = t.value(n.id).array();
  const auto dmu = g * (T(1) - a.square());
  t.accumulate(n.inputs[0], dmu.matrix());
  t.accumulate(n.inputs[1], (dmu * n.aux.array()).matrix());  // aux = sigma * eps
  t.accumulate(n.inputs[2], (dmu * t.value(n.inputs[1]).array().exp()).matrix());
}

template <class T> void squash_log_prob_bw(Tape<T>& t, Node<T>& n) {
  const Node<T>& action = t.node(n.inputs[3]);
  const Eigen::Index d = action.rows;
  const auto g = t.grad_in(n).array().replicate(d, 1);
  const auto a = t.value(action.id).array();
  t.accumulate(n.inputs[0], (g * T(2) * a).matrix());
  t.accumulate(n.inputs[1], (g * (T(2) * a * action.aux.array() - T(1))).matrix());
  t.accumulate(n.inputs[2], (g * (T(2) * a * t.value(n.inputs[1]).array().exp() - t.value(n.inputs[2]).array())).matrix());
}

template <class T> void gaussian_log_prob_bw(Tape<T>& t, Node<T>& n) {
  const Eigen::Index d = t.node(n.inputs[0]).rows;
  const auto g = t.grad_in(n).array().replicate(d, 1);
  const auto z = n.aux.array();                  // (x - mu) / sigma
  const auto inv_sigma = n.aux2.array();          // 1 / sigma
  t.accumulate(n.inputs[0], (g * z * inv_sigma).matrix());
  t.accumulate(n.inputs[1], (g * (z.square() - T(1))).matrix());
  t.accumulate(n.inputs[2], (-g * z * inv_sigma).matrix());
}

template <class T> void gaussian_kl_bw(Tape<T>& t, Node<T>& n) {
  const int mu_p = n.inputs[0], ls_p = n.inputs[1], mu_q = n.inputs[2], ls_q = n.inputs[3];
  const Eigen::Index d = t.node(mu_p).rows;
  const auto g = t.grad_in(n).array().replicate(d, 1);
  const auto diff = (t.value(mu_p) - t.value(mu_q)).array();
  const auto inv_var_q = (T(-2) * t.value(ls_q).array()).exp();
  const auto ratio = (T(2) * (t.value(ls_p) - t.value(ls_q)).array()).exp();  // var_p / var_q
  t.accumulate(mu_p, (g * diff * inv_var_q).matrix());
  t.accumulate(mu_q, (-g * diff * inv_var_q).matrix());
  t.accumulate(ls_p, (g * (ratio - T(1))).matrix());
  t.accumulate(ls_q, (g * (T(1) - ratio - diff.square() * inv_var_q)).matrix());
}

template <class T> void spatial_embedding_bw(Tape<T>& t, Node<T>& n) {
  const int masks = n.inputs[0], x = n.inputs[1];
  const Eigen::Index f = t.node(masks).rows, hw = t.node(masks).cols;
  const Eigen::Index cb = t.node(x).rows / hw * t.node(x).cols;
  using ConstMap = Eigen::Map<const Matrix<T>>;
  const ConstMap g(t.grad_in(n).data(), f, cb);
  const ConstMap xs(t.value(x).data(), hw, cb);
  t.accumulate_product(masks, g, false, xs, true);
  if (t.wants_grad(x)) {
    n.aux.resize(hw, cb);
    t.gemm().run(Eigen::Map<Matrix<T>>(n.aux.data(), hw, cb), t.value(masks), true, g, false, false);
    t.accumulate(x, ConstMap(n.aux.data(), t.node(x).rows, t.node(x).cols));
  }
}

}  // namespace fused_detail

namespace fused_detail {
template <class T>
Var<T> layer_norm(Var<T> x, Var<T> gamma, Var<T> beta, T eps, bool with_tanh, const char* op) {
  Tape<T>& t = *x.tape;
  t.check_var(x, op);
  t.check_var(gamma, op);
  t.check_var(beta, op);
  if (gamma.rows() != x.rows() || gamma.cols() != 1 || beta.rows() != x.rows() || beta.cols() != 1)
    throw std::invalid_argument(std::string(op) + ": input " + t.shape(x.id) + " needs scale and bias " + std::to_string(x.rows()) +
                                "x1, got " + t.shape(gamma.id) + " and " + t.shape(beta.id));
  Node<T>& n = t.push(x.rows(), x.cols(), &layer_norm_bw<T>, {x.id, gamma.id, beta.id});
  n.index[0] = with_tanh ? 1 : 0;
  const auto xv = t.value(x);
  const auto gv = t.value(gamma).col(0).array();
  const auto bv = t.value(beta).col(0).array();
  n.aux.resize(x.rows(), x.cols());
  n.aux2.resize(1, x.cols());
  auto y = t.out(n);
  const T inv_d = T(1) / T(x.rows());
  t.for_columns(x.cols(), x.rows() * x.cols(), [&](Eigen::Index c0, Eigen::Index c1) {
    for (Eigen::Index c = c0; c < c1; ++c) {
      const auto xc = xv.col(c).array();
      const T mu = xc.sum() * inv_d;
      const T inv_std = T(1) / std::sqrt((xc - mu).square().sum() * inv_d + eps);
      n.aux2(0, c) = inv_std;
      auto xhat = n.aux.col(c).array();
      xhat = (xc - mu) * inv_std;
      if (with_tanh) y.col(c).array() = (xhat * gv + bv).tanh();
      else y.col(c).array() = xhat * gv + bv;
    }
  });
  return {&t, n.id};
}
}  // namespace fused_detail

// Per-column layer normalisation y = gamma * (x - mean) / sqrt(var + eps) + beta,
// with x (features x batch) and gamma, beta (features x 1).
template <class T>
Var<T> layer_norm(Var<T> x, Var<T> gamma, Var<T> beta, Scalar<T> eps = Scalar<T>(1e-5)) {
  return fused_detail::layer_norm(x, gamma, beta, eps, false, "layer_norm");
}
// tanh(layer_norm(x, gamma, beta)) in one node: one pass fewer forward and backward.
template <class T>
Var<T> layer_norm_tanh(Var<T> x, Var<T> gamma, Var<T> beta, Scalar<T> eps = Scalar<T>(1e-5)) {
  return fused_detail::layer_norm(x, gamma, beta, eps, true, "layer_norm_tanh");
}

template <class T>
struct SquashedSample {
  Var<T> action;    // tanh(mu + sigma * eps), in (-1, 1)
  Var<T> log_prob;  // 1 x batch: log density of the squashed action
};

// Reparameterised sample of a tanh-squashed diagonal Gaussian and its log-probability, using the
// stable log-det log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)). eps is standard normal noise.
template <class T>
SquashedSample<T> squashed_gaussian_sample(Var<T> mu, Var<T> log_std, Var<T> eps) {
  ops_detail::require_same_shape(mu, log_std, "squashed_gaussian_sample");
  ops_detail::require_same_shape(mu, eps, "squashed_gaussian_sample");
  Tape<T>& t = *mu.tape;
  int action_id;
  {
    Node<T>& a = t.push(mu.rows(), mu.cols(), &fused_detail::squash_action_bw<T>, {mu.id, log_std.id, eps.id});
    a.aux = t.value(log_std).array().exp() * t.value(eps).array();
    t.out(a) = (t.value(mu) + a.aux).array().tanh().matrix();
    action_id = a.id;
  }
  Node<T>& lp = t.push(1, mu.cols(), &fused_detail::squash_log_prob_bw<T>, {mu.id, log_std.id, eps.id, action_id});
  const auto e = t.value(eps).array();
  const auto u = t.value(mu).array() + t.node(action_id).aux.array();
  // Elementwise into a buffer, then summed: a column sum of the expression itself evaluates it
  // about 7x slower (short columns).
  lp.aux = T(-0.5) * e.square() - t.value(log_std).array() - fused_detail::half_log_two_pi<T>() - ops_detail::tanh_log_det(u);
  t.out(lp) = lp.aux.colwise().sum();
  return {{&t, action_id}, {&t, lp.id}};
}

// Log-density (1 x batch) of x under the diagonal Gaussian N(mu, exp(log_std)^2), before any squashing.
template <class T>
Var<T> gaussian_log_prob(Var<T> mu, Var<T> log_std, Var<T> x) {
  ops_detail::require_same_shape(mu, log_std, "gaussian_log_prob");
  ops_detail::require_same_shape(mu, x, "gaussian_log_prob");
  Tape<T>& t = *mu.tape;
  Node<T>& n = t.push(1, mu.cols(), &fused_detail::gaussian_log_prob_bw<T>, {mu.id, log_std.id, x.id});
  n.aux2 = (-t.value(log_std).array()).exp().matrix();
  n.aux = ((t.value(x) - t.value(mu)).array() * n.aux2.array()).matrix();
  t.out(n) = (T(-0.5) * n.aux.array().square() - t.value(log_std).array() - fused_detail::half_log_two_pi<T>())
                 .colwise()
                 .sum()
                 .matrix();
  return {&t, n.id};
}

// KL(p || q) (1 x batch) between diagonal Gaussians given by means and log-stds. Because tanh is a
// bijection it is also the KL between the tanh-squashed policies.
template <class T>
Var<T> gaussian_kl(Var<T> mu_p, Var<T> log_std_p, Var<T> mu_q, Var<T> log_std_q) {
  ops_detail::require_same_shape(mu_p, log_std_p, "gaussian_kl");
  ops_detail::require_same_shape(mu_p, mu_q, "gaussian_kl");
  ops_detail::require_same_shape(mu_p, log_std_q, "gaussian_kl");
  Tape<T>& t = *mu_p.tape;
  Node<T>& n = t.push(1, mu_p.cols(), &fused_detail::gaussian_kl_bw<T>, {mu_p.id, log_std_p.id, mu_q.id, log_std_q.id});
  const auto lp = t.value(log_std_p).array();
  const auto lq = t.value(log_std_q).array();
  const auto diff = (t.value(mu_p) - t.value(mu_q)).array();
  n.aux = (lq - lp + ((T(2) * lp).exp() + diff.square()) * (T(-2) * lq).exp() * T(0.5) - T(0.5)).matrix();
  t.out(n) = n.aux.colwise().sum();  // buffered first, as in squashed_gaussian_sample
  return {&t, n.id};
}

// Spatial learned embedding: masks (F x H*W), x (C*H*W x batch) with each column a C-order
// (C, H, W) feature map. Output (F*C x batch): entry f + F*c of column b is sum_hw x[c, hw, b] * M[f, hw].
template <class T>
Var<T> spatial_embedding(Var<T> masks, Var<T> x) {
  Tape<T>& t = *masks.tape;
  t.check_var(masks, "spatial_embedding");
  t.check_var(x, "spatial_embedding");
  const Eigen::Index f = masks.rows(), hw = masks.cols();
  if (x.rows() % hw != 0)
    throw std::invalid_argument("spatial_embedding: input " + t.shape(x.id) + " has rows not a multiple of H*W = " + std::to_string(hw));
  const Eigen::Index c = x.rows() / hw;
  Node<T>& n = t.push(f * c, x.cols(), &fused_detail::spatial_embedding_bw<T>, {masks.id, x.id});
  t.gemm().run(Eigen::Map<Matrix<T>>(n.own_value.data(), f, c * x.cols()), t.value(masks), false,
               Eigen::Map<const Matrix<T>>(t.value(x).data(), hw, c * x.cols()), false, false);
  return {&t, n.id};
}

}  // namespace cider

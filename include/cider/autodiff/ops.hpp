#pragma once
// Differentiable operations on tape variables. Shapes are checked and a mismatch throws
// std::invalid_argument naming the op and both shapes. Elementwise ops keep the shape; reductions
// follow Eigen's naming: colwise_* reduces each column (features) to one row (1 x batch),
// rowwise_* reduces each row (over the batch) to one column (features x 1).

#include "cider/autodiff/tape.hpp"

#include <cmath>
#include <string>
#include <vector>

namespace cider {
namespace ops_detail {

template <class T>
void require_same_shape(Var<T> a, Var<T> b, const char* op) {
  a.tape->check_var(a, op);
  a.tape->check_var(b, op);
  if (a.rows() != b.rows() || a.cols() != b.cols())
    throw std::invalid_argument(std::string(op) + ": shapes " + a.tape->shape(a.id) + " and " + a.tape->shape(b.id) + " differ");
}

// Numerically stable softplus log(1 + e^x) and logistic sigmoid, coefficient-wise.
template <class Derived>
auto softplus(const Eigen::ArrayBase<Derived>& x) {
  using S = typename Derived::Scalar;
  return x.cwiseMax(S(0)) + (-x.abs()).exp().log1p();
}
// log(1 - tanh(u)^2), the log-Jacobian of the tanh squashing, coefficient-wise and stable for
// large |u|: 2 (log 2 - u - softplus(-2u)).
template <class Derived>
auto tanh_log_det(const Eigen::ArrayBase<Derived>& u) {
  using S = typename Derived::Scalar;
  return S(2) * (S(0.69314718055994530942) - u - softplus(S(-2) * u));
}
template <class Derived>
auto sigmoid(const Eigen::ArrayBase<Derived>& x) {
  using S = typename Derived::Scalar;
  return S(0.5) * ((S(0.5) * x).tanh() + S(1));
}

// Adds the row sums of g (rows x cols) to the gradient of node id (rows x 1), column by column:
// contiguous vector adds, about twice as fast as Eigen's rowwise().sum() of a column-major matrix.
template <class T>
void accumulate_row_sums(Tape<T>& t, int id, typename Tape<T>::ConstMap g) {
  t.accumulate_with(id, [&](typename Tape<T>::Map d, bool assign) {
    Eigen::Index c = 0;
    if (assign && g.cols() == 0) d.setZero();
    else if (assign) d.col(0) = g.col(c++);
    for (; c < g.cols(); ++c) d.col(0) += g.col(c);
  });
}

template <class T> void add_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], t.grad_in(n));
  t.accumulate(n.inputs[1], t.grad_in(n));
}
template <class T> void sub_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], t.grad_in(n));
  t.accumulate(n.inputs[1], -t.grad_in(n));
}
template <class T> void mul_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], t.grad_in(n).cwiseProduct(t.value(n.inputs[1])));
  t.accumulate(n.inputs[1], t.grad_in(n).cwiseProduct(t.value(n.inputs[0])));
}
template <class T> void scale_bw(Tape<T>& t, Node<T>& n) { t.accumulate(n.inputs[0], n.scalar[0] * t.grad_in(n)); }
template <class T> void identity_bw(Tape<T>& t, Node<T>& n) { t.accumulate(n.inputs[0], t.grad_in(n)); }
template <class T> void matmul_bw(Tape<T>& t, Node<T>& n) {
  const auto g = t.grad_in(n);
  t.accumulate_product(n.inputs[0], g, false, t.value(n.inputs[1]), true);
  t.accumulate_product(n.inputs[1], t.value(n.inputs[0]), true, g, false);
}
template <class T> void linear_bw(Tape<T>& t, Node<T>& n) {
  const auto g = t.grad_in(n);
  const int w = n.inputs[0], x = n.inputs[1], b = n.inputs[2];
  t.accumulate_product(w, g, false, t.value(x), true);
  t.accumulate_product(x, t.value(w), true, g, false);
  accumulate_row_sums(t, b, g);
}
// W = [W1 W2] is column-major, so its column blocks W1 (out x in1) and W2 (out x in2) are
// contiguous, and so are the matching blocks of its gradient: no slicing copies.
template <class T> void linear_concat_bw(Tape<T>& t, Node<T>& n) {
  using ConstMap = typename Tape<T>::ConstMap;
  using Map = typename Tape<T>::Map;
  const auto g = t.grad_in(n);
  const int w = n.inputs[0], x1 = n.inputs[1], x2 = n.inputs[2], b = n.inputs[3];
  const Eigen::Index out = n.rows, in1 = t.node(x1).rows, in2 = t.node(x2).rows;
  const auto wv = t.value(w);
  const ConstMap w1(wv.data(), out, in1), w2(wv.data() + out * in1, out, in2);
  t.accumulate_with(w, [&](Map dw, bool assign) {
    if (in1 > 0) t.gemm().run(Map(dw.data(), out, in1), g, false, t.value(x1), true, !assign);
    if (in2 > 0) t.gemm().run(Map(dw.data() + out * in1, out, in2), g, false, t.value(x2), true, !assign);
  });
  if (in1 > 0) t.accumulate_product(x1, w1, true, g, false);
  if (in2 > 0) t.accumulate_product(x2, w2, true, g, false);
  accumulate_row_sums(t, b, g);
}
template <class T> void broadcast_bw(Tape<T>& t, Node<T>& n) {
  const int x = n.inputs[0];
  const auto g = t.grad_in(n);
  const Node<T>& in = t.node(x);
  if (in.rows == n.rows && in.cols == n.cols) t.accumulate(x, g);
  else if (in.rows == 1 && in.cols == 1) t.accumulate(x, Matrix<T>::Constant(1, 1, g.sum()));
  else if (in.cols == 1) accumulate_row_sums(t, x, g);
  else t.accumulate(x, g.colwise().sum());
}
template <class T> void tanh_bw(Tape<T>& t, Node<T>& n) {
  const auto y = t.value(n.id).array();
  t.accumulate(n.inputs[0], (t.grad_in(n).array() * (T(1) - y.square())).matrix());
}
template <class T> void relu_bw(Tape<T>& t, Node<T>& n) {
  const auto x = t.value(n.inputs[0]).array();
  t.accumulate(n.inputs[0], (x > T(0)).select(t.grad_in(n).array(), T(0)).matrix());
}
template <class T> void exp_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], t.grad_in(n).cwiseProduct(t.value(n.id)));
}
template <class T> void log_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], t.grad_in(n).cwiseQuotient(t.value(n.inputs[0])));
}
template <class T> void softplus_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], (t.grad_in(n).array() * sigmoid(t.value(n.inputs[0]).array())).matrix());
}
template <class T> void square_bw(Tape<T>& t, Node<T>& n) {
  t.accumulate(n.inputs[0], (T(2) * t.grad_in(n).array() * t.value(n.inputs[0]).array()).matrix());
}
template <class T> void clamp_bw(Tape<T>& t, Node<T>& n) {
  const auto x = t.value(n.inputs[0]).array();
  t.accumulate(n.inputs[0], (x >= n.scalar[0] && x <= n.scalar[1]).select(t.grad_in(n).array(), T(0)).matrix());
}
template <class T> void min_bw(Tape<T>& t, Node<T>& n) {
  const auto a = t.value(n.inputs[0]).array();
  const auto b = t.value(n.inputs[1]).array();
  const auto g = t.grad_in(n).array();
  t.accumulate(n.inputs[0], (a <= b).select(g, T(0)).matrix());
  t.accumulate(n.inputs[1], (a <= b).select(T(0), g).matrix());
}
template <class T> void sum_bw(Tape<T>& t, Node<T>& n) {
  const Node<T>& in = t.node(n.inputs[0]);
  t.accumulate(n.inputs[0], Matrix<T>::Constant(in.rows, in.cols, n.scalar[0] * t.grad_in(n)(0, 0)));
}
template <class T> void colwise_sum_bw(Tape<T>& t, Node<T>& n) {
  const Node<T>& in = t.node(n.inputs[0]);
  t.accumulate(n.inputs[0], n.scalar[0] * t.grad_in(n).replicate(in.rows, 1));
}
template <class T> void rowwise_sum_bw(Tape<T>& t, Node<T>& n) {
  const Node<T>& in = t.node(n.inputs[0]);
  t.accumulate(n.inputs[0], n.scalar[0] * t.grad_in(n).replicate(1, in.cols));
}
template <class T> void colwise_min_bw(Tape<T>& t, Node<T>& n) {
  const auto x = t.value(n.inputs[0]);
  const auto g = t.grad_in(n);
  Matrix<T>& scratch = n.aux;  // the gradient lands on the first row holding each column's minimum
  scratch.setZero(x.rows(), x.cols());
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    Eigen::Index r;
    x.col(c).minCoeff(&r);
    scratch(r, c) = g(0, c);
  }
  t.accumulate(n.inputs[0], scratch);
}
template <class T> void concat_rows_bw(Tape<T>& t, Node<T>& n) {
  const auto g = t.grad_in(n);
  Eigen::Index row = 0;
  for (int in : n.inputs) {
    const Eigen::Index r = t.node(in).rows;
    t.accumulate(in, g.middleRows(row, r));
    row += r;
  }
}
template <class T> void slice_rows_bw(Tape<T>& t, Node<T>& n) {
  // Only the sliced rows receive gradient: the others get zeros the first time, nothing after.
  const auto g = t.grad_in(n);
  t.accumulate_with(n.inputs[0], [&](typename Tape<T>::Map dx, bool assign) {
    if (assign) dx.setZero();
    dx.middleRows(n.index[0], n.rows) += g;
  });
}

}  // namespace ops_detail

template <class T>
Var<T> operator+(Var<T> a, Var<T> b) {
  ops_detail::require_same_shape(a, b, "add");
  Tape<T>& t = *a.tape;
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::add_bw<T>, {a.id, b.id});
  t.out(n) = t.value(a) + t.value(b);
  return {&t, n.id};
}
template <class T>
Var<T> operator-(Var<T> a, Var<T> b) {
  ops_detail::require_same_shape(a, b, "sub");
  Tape<T>& t = *a.tape;
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::sub_bw<T>, {a.id, b.id});
  t.out(n) = t.value(a) - t.value(b);
  return {&t, n.id};
}
// Elementwise product.
template <class T>
Var<T> mul(Var<T> a, Var<T> b) {
  ops_detail::require_same_shape(a, b, "mul");
  Tape<T>& t = *a.tape;
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::mul_bw<T>, {a.id, b.id});
  t.out(n) = t.value(a).cwiseProduct(t.value(b));
  return {&t, n.id};
}
// Scalars in ops are non-deduced (scale(v, 0.5) works for a float v).
template <class T>
using Scalar = typename Var<T>::Scalar;

template <class T>
Var<T> scale(Var<T> a, Scalar<T> s) {
  Tape<T>& t = *a.tape;
  t.check_var(a, "scale");
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::scale_bw<T>, {a.id});
  n.scalar[0] = s;
  t.out(n) = s * t.value(a);
  return {&t, n.id};
}
template <class T>
Var<T> operator*(Scalar<T> s, Var<T> a) { return scale(a, s); }
template <class T>
Var<T> operator*(Var<T> a, Scalar<T> s) { return scale(a, s); }
template <class T>
Var<T> operator-(Var<T> a) { return scale(a, T(-1)); }
template <class T>
Var<T> add_scalar(Var<T> a, Scalar<T> s) {
  Tape<T>& t = *a.tape;
  t.check_var(a, "add_scalar");
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::identity_bw<T>, {a.id});
  t.out(n) = (t.value(a).array() + s).matrix();
  return {&t, n.id};
}

template <class T>
Var<T> matmul(Var<T> a, Var<T> b) {
  Tape<T>& t = *a.tape;
  t.check_var(a, "matmul");
  t.check_var(b, "matmul");
  if (a.cols() != b.rows())
    throw std::invalid_argument("matmul: " + t.shape(a.id) + " times " + t.shape(b.id) + ": inner sizes differ");
  Node<T>& n = t.push(a.rows(), b.cols(), &ops_detail::matmul_bw<T>, {a.id, b.id});
  t.gemm().run(t.out(n), t.value(a), false, t.value(b), false, false);
  return {&t, n.id};
}

// W x + b, with W (out x in), x (in x batch), b (out x 1): one fused node.
template <class T>
Var<T> linear(Var<T> w, Var<T> x, Var<T> b) {
  Tape<T>& t = *w.tape;
  t.check_var(w, "linear");
  t.check_var(x, "linear");
  t.check_var(b, "linear");
  if (w.cols() != x.rows() || b.rows() != w.rows() || b.cols() != 1)
    throw std::invalid_argument("linear: weight " + t.shape(w.id) + ", input " + t.shape(x.id) + ", bias " + t.shape(b.id) +
                                " do not fit (expected weight out x in, input in x batch, bias out x 1)");
  Node<T>& n = t.push(w.rows(), x.cols(), &ops_detail::linear_bw<T>, {w.id, x.id, b.id});
  auto y = t.out(n);
  y.colwise() = t.value(b).col(0);  // the GEMM then accumulates onto the bias: no zeroing pass
  t.gemm().run(y, t.value(w), false, t.value(x), false, true);
  return {&t, n.id};
}

// linear(w, concat_rows({x1, x2}), b) without building the concatenation: W (out x (in1 + in2)),
// x1 (in1 x batch), x2 (in2 x batch), b (out x 1). The backward pass computes dW and db where
// they take a gradient, and dx1 = W1^T dY, dx2 = W2^T dY only for the inputs that take one (a
// critic's first layer in the actor update needs the action's gradient, not the features').
template <class T>
Var<T> linear_concat(Var<T> w, Var<T> x1, Var<T> x2, Var<T> b) {
  Tape<T>& t = *w.tape;
  t.check_var(w, "linear_concat");
  t.check_var(x1, "linear_concat");
  t.check_var(x2, "linear_concat");
  t.check_var(b, "linear_concat");
  if (x1.cols() != x2.cols() || w.cols() != x1.rows() + x2.rows() || b.rows() != w.rows() || b.cols() != 1)
    throw std::invalid_argument("linear_concat: weight " + t.shape(w.id) + ", inputs " + t.shape(x1.id) + " and " + t.shape(x2.id) +
                                ", bias " + t.shape(b.id) +
                                " do not fit (expected weight out x (in1 + in2), inputs in1 x batch and in2 x batch, bias out x 1)");
  Node<T>& n = t.push(w.rows(), x1.cols(), &ops_detail::linear_concat_bw<T>, {w.id, x1.id, x2.id, b.id});
  const Eigen::Index out = w.rows(), in1 = x1.rows(), in2 = x2.rows();
  const auto wv = t.value(w);
  auto y = t.out(n);
  y.colwise() = t.value(b).col(0);  // both GEMMs accumulate onto the bias
  if (in1 > 0) t.gemm().run(y, typename Tape<T>::ConstMap(wv.data(), out, in1), false, t.value(x1), false, true);
  if (in2 > 0) t.gemm().run(y, typename Tape<T>::ConstMap(wv.data() + out * in1, out, in2), false, t.value(x2), false, true);
  return {&t, n.id};
}

// Repeats a 1x1, rows x 1 or 1 x cols variable to rows x cols; the backward pass sums.
template <class T>
Var<T> broadcast(Var<T> x, Eigen::Index rows, Eigen::Index cols) {
  Tape<T>& t = *x.tape;
  t.check_var(x, "broadcast");
  const bool ok = (x.rows() == 1 || x.rows() == rows) && (x.cols() == 1 || x.cols() == cols);
  if (!ok) throw std::invalid_argument("broadcast: cannot broadcast " + t.shape(x.id) + " to " + std::to_string(rows) + "x" + std::to_string(cols));
  Node<T>& n = t.push(rows, cols, &ops_detail::broadcast_bw<T>, {x.id});
  t.out(n) = t.value(x).replicate(rows / x.rows(), cols / x.cols());
  return {&t, n.id};
}

#define CIDER_UNARY_OP(NAME, BW, EXPR)                                \
  template <class T>                                                  \
  Var<T> NAME(Var<T> x) {                                             \
    Tape<T>& t = *x.tape;                                             \
    t.check_var(x, #NAME);                                            \
    Node<T>& n = t.push(x.rows(), x.cols(), &ops_detail::BW<T>, {x.id}); \
    const auto a = t.value(x).array();                                \
    t.out(n) = (EXPR).matrix();                                       \
    return {&t, n.id};                                                \
  }
CIDER_UNARY_OP(tanh, tanh_bw, a.tanh())
CIDER_UNARY_OP(relu, relu_bw, a.cwiseMax(T(0)))
CIDER_UNARY_OP(exp, exp_bw, a.exp())
CIDER_UNARY_OP(log, log_bw, a.log())
CIDER_UNARY_OP(softplus, softplus_bw, ops_detail::softplus(a))
CIDER_UNARY_OP(square, square_bw, a.square())
#undef CIDER_UNARY_OP

// Elementwise clamp to [lo, hi]; gradient passes only inside the interval.
template <class T>
Var<T> clamp(Var<T> x, Scalar<T> lo, Scalar<T> hi) {
  Tape<T>& t = *x.tape;
  t.check_var(x, "clamp");
  if (!(lo <= hi)) throw std::invalid_argument("clamp: lo must not exceed hi");
  Node<T>& n = t.push(x.rows(), x.cols(), &ops_detail::clamp_bw<T>, {x.id});
  n.scalar[0] = lo;
  n.scalar[1] = hi;
  t.out(n) = t.value(x).cwiseMax(lo).cwiseMin(hi);
  return {&t, n.id};
}

// Elementwise minimum; on ties the gradient goes to a.
template <class T>
Var<T> min(Var<T> a, Var<T> b) {
  ops_detail::require_same_shape(a, b, "min");
  Tape<T>& t = *a.tape;
  Node<T>& n = t.push(a.rows(), a.cols(), &ops_detail::min_bw<T>, {a.id, b.id});
  t.out(n) = t.value(a).cwiseMin(t.value(b));
  return {&t, n.id};
}

namespace ops_detail {
template <class T>
Var<T> reduce(Var<T> x, int axis, bool mean, const char* op) {
  Tape<T>& t = *x.tape;
  t.check_var(x, op);
  const auto v = t.value(x);
  if (axis == 0) {  // all
    Node<T>& n = t.push(1, 1, &sum_bw<T>, {x.id});
    n.scalar[0] = mean ? T(1) / T(v.size()) : T(1);
    t.out(n)(0, 0) = n.scalar[0] * v.sum();
    return {&t, n.id};
  }
  if (axis == 1) {  // colwise: 1 x cols
    Node<T>& n = t.push(1, x.cols(), &colwise_sum_bw<T>, {x.id});
    n.scalar[0] = mean ? T(1) / T(v.rows()) : T(1);
    t.out(n).noalias() = n.scalar[0] * v.colwise().sum();
    return {&t, n.id};
  }
  Node<T>& n = t.push(x.rows(), 1, &rowwise_sum_bw<T>, {x.id});  // rowwise: rows x 1
  n.scalar[0] = mean ? T(1) / T(v.cols()) : T(1);
  t.out(n).noalias() = n.scalar[0] * v.rowwise().sum();
  return {&t, n.id};
}
}  // namespace ops_detail

template <class T> Var<T> sum(Var<T> x) { return ops_detail::reduce(x, 0, false, "sum"); }
template <class T> Var<T> mean(Var<T> x) { return ops_detail::reduce(x, 0, true, "mean"); }
template <class T> Var<T> colwise_sum(Var<T> x) { return ops_detail::reduce(x, 1, false, "colwise_sum"); }
template <class T> Var<T> colwise_mean(Var<T> x) { return ops_detail::reduce(x, 1, true, "colwise_mean"); }
template <class T> Var<T> rowwise_sum(Var<T> x) { return ops_detail::reduce(x, 2, false, "rowwise_sum"); }
template <class T> Var<T> rowwise_mean(Var<T> x) { return ops_detail::reduce(x, 2, true, "rowwise_mean"); }

// Minimum over the rows of each column (1 x cols), e.g. over the members of a critic ensemble.
template <class T>
Var<T> colwise_min(Var<T> x) {
  Tape<T>& t = *x.tape;
  t.check_var(x, "colwise_min");
  Node<T>& n = t.push(1, x.cols(), &ops_detail::colwise_min_bw<T>, {x.id});
  t.out(n).noalias() = t.value(x).colwise().minCoeff();
  return {&t, n.id};
}

// Stacks variables with equal column counts on top of each other.
template <class T>
Var<T> concat_rows(const Var<T>* first, const Var<T>* last) {
  if (first == last) throw std::invalid_argument("concat_rows: no inputs");
  Tape<T>& t = *first->tape;
  Eigen::Index rows = 0;
  for (const Var<T>* p = first; p != last; ++p) {
    t.check_var(*p, "concat_rows");
    if (p->cols() != first->cols())
      throw std::invalid_argument("concat_rows: inputs " + t.shape(first->id) + " and " + t.shape(p->id) + " differ in columns");
    rows += p->rows();
  }
  Node<T>& n = t.push_inputs(rows, first->cols(), &ops_detail::concat_rows_bw<T>, first, last);
  auto y = t.out(n);
  Eigen::Index row = 0;
  for (const Var<T>* p = first; p != last; ++p) {
    y.middleRows(row, p->rows()) = t.value(*p);
    row += p->rows();
  }
  return {&t, n.id};
}
template <class T>
Var<T> concat_rows(std::initializer_list<Var<T>> parts) { return concat_rows(parts.begin(), parts.end()); }
template <class T>
Var<T> concat_rows(const std::vector<Var<T>>& parts) { return concat_rows(parts.data(), parts.data() + parts.size()); }

// Rows [start, start + count) of x.
template <class T>
Var<T> slice_rows(Var<T> x, Eigen::Index start, Eigen::Index count) {
  Tape<T>& t = *x.tape;
  t.check_var(x, "slice_rows");
  if (start < 0 || count <= 0 || start + count > x.rows())
    throw std::invalid_argument("slice_rows: rows [" + std::to_string(start) + ", " + std::to_string(start + count) +
                                ") outside " + t.shape(x.id));
  Node<T>& n = t.push(count, x.cols(), &ops_detail::slice_rows_bw<T>, {x.id});
  n.index[0] = start;
  t.out(n) = t.value(x).middleRows(start, count);
  return {&t, n.id};
}

// The same value, seen as a constant: no gradient flows back through it.
template <class T>
Var<T> stop_gradient(Var<T> x) {
  Tape<T>& t = *x.tape;
  t.check_var(x, "stop_gradient");
  const T* data = t.value(x).data();
  return t.view(data, x.rows(), x.cols());
}

}  // namespace cider

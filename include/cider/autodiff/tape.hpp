#pragma once
// Reverse-mode automatic differentiation over Eigen matrices (features x batch, column-major).
//
// A Tape records nodes in creation order; backward() walks them in reverse. Nodes live in a pool
// that keeps its storage across reset(), so a graph of fixed shapes rebuilt every step allocates
// nothing once warmed up. Parameters enter as views of a ParamStore: a group the tape's mask
// allows receives gradients (accumulated into the store's gradient buffer), any other group is a
// constant for this tape. One tape per loss stream; tapes are not shared between threads.

#include "cider/autodiff/gemm.hpp"
#include "cider/core/params.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

template <class T>
class Tape;

// Handle to a node on a tape. Cheap to copy; valid until the tape is reset.
template <class T>
struct Var {
  using Scalar = T;
  Tape<T>* tape = nullptr;
  int id = -1;

  Eigen::Index rows() const { return tape->node(id).rows; }
  Eigen::Index cols() const { return tape->node(id).cols; }
  Eigen::Map<const Matrix<T>> value() const { return tape->value(id); }
  Eigen::Map<const Matrix<T>> grad() const { return tape->grad(id); }
  bool requires_grad() const { return tape->node(id).requires_grad; }
};

template <class T>
struct Node {
  using Backward = void (*)(Tape<T>&, Node<T>&);

  int id = -1;
  Eigen::Index rows = 0;
  Eigen::Index cols = 0;
  Matrix<T> own_value;
  Matrix<T> own_grad;
  Matrix<T> aux;   // intermediates an op keeps for its backward pass
  Matrix<T> aux2;
  Matrix<T> scratch;  // temporaries of the backward pass (kept, so nothing is allocated after warm-up)
  const T* ext_value = nullptr;  // a view (parameter, user buffer, stop-gradient) instead of own_value
  T* ext_grad = nullptr;         // gradients accumulate here (parameter of a trainable group)
  std::vector<int> inputs;
  T scalar[2] = {T(0), T(0)};
  Eigen::Index index[2] = {0, 0};
  Backward backward = nullptr;
  bool requires_grad = false;
  bool has_grad = false;
};

template <class T>
class Tape {
 public:
  using MatrixT = Matrix<T>;
  using Map = Eigen::Map<MatrixT>;
  using ConstMap = Eigen::Map<const MatrixT>;

  // Drops every node (keeping their storage) and sets which parameter groups take gradients.
  void reset(GroupMask trainable = GroupMask()) {
    size_ = 0;
    trainable_ = trainable;
  }
  GroupMask trainable() const { return trainable_; }
  int size() const { return size_; }

  // A constant copied onto the tape.
  template <class Derived>
  Var<T> constant(const Eigen::MatrixBase<Derived>& m) {
    Node<T>& n = push(m.rows(), m.cols(), nullptr, {});
    n.own_value = m;
    return {this, n.id};
  }
  // A constant viewed in place: the buffer must outlive the tape's use of it.
  Var<T> view(const T* data, Eigen::Index rows, Eigen::Index cols) {
    Node<T>& n = push(rows, cols, nullptr, {}, false);
    n.ext_value = data;
    return {this, n.id};
  }
  Var<T> view(const MatrixT& m) { return view(m.data(), m.rows(), m.cols()); }
  // Views of several matrices into `out` (which keeps its capacity between calls).
  const std::vector<Var<T>>& views(const std::vector<MatrixT>& ms, std::vector<Var<T>>& out) {
    out.resize(ms.size());
    for (std::size_t i = 0; i < ms.size(); ++i) out[i] = view(ms[i]);
    return out;
  }
  // A leaf that takes gradients into the tape's own buffer (read it with grad()).
  template <class Derived>
  Var<T> variable(const Eigen::MatrixBase<Derived>& m) {
    Node<T>& n = push(m.rows(), m.cols(), nullptr, {});
    n.own_value = m;
    n.requires_grad = true;
    return {this, n.id};
  }
  // A parameter tensor; trainable if its group is in the tape's mask.
  Var<T> param(ParamStore<T>& store, const ParamRef& ref) {
    Node<T>& n = push(ref.rows, ref.cols, nullptr, {}, false);
    n.ext_value = store.values(ref.group).data() + ref.offset;
    if (trainable_.allows(ref.group)) {
      n.ext_grad = store.grads(ref.group).data() + ref.offset;
      n.requires_grad = true;
    }
    return {this, n.id};
  }
  Var<T> param(const ParamStore<T>& store, const ParamRef& ref) {
    Node<T>& n = push(ref.rows, ref.cols, nullptr, {}, false);
    n.ext_value = store.values(ref.group).data() + ref.offset;
    return {this, n.id};
  }

  // Gradient of a 1x1 output with respect to every node that requires one.
  void backward(Var<T> output) {
    check_var(output, "backward");
    if (output.rows() != 1 || output.cols() != 1)
      throw std::invalid_argument("backward: output is " + shape(output.id) + ", expected 1x1 (pass a seed otherwise)");
    MatrixT& seed = seed_;
    seed.setOnes(1, 1);
    backward(output, seed);
  }
  // Vector-Jacobian product: backpropagates `seed` (same shape as output) from output.
  template <class Derived>
  void backward(Var<T> output, const Eigen::MatrixBase<Derived>& seed) {
    check_var(output, "backward");
    if (seed.rows() != output.rows() || seed.cols() != output.cols())
      throw std::invalid_argument("backward: seed is " + std::to_string(seed.rows()) + "x" + std::to_string(seed.cols()) +
                                  ", output is " + shape(output.id));
    for (int i = 0; i < size_; ++i) nodes_[i].has_grad = false;
    accumulate(output.id, seed);
    for (int i = output.id; i >= 0; --i) {
      Node<T>& n = nodes_[i];
      if (n.backward && n.requires_grad && n.has_grad) n.backward(*this, n);
    }
  }

  ConstMap value(int id) const {
    const Node<T>& n = nodes_[id];
    return ConstMap(n.ext_value ? n.ext_value : n.own_value.data(), n.rows, n.cols);
  }
  ConstMap value(Var<T> v) const { return value(v.id); }
  // Gradient of a node after backward(); zero if it received none.
  ConstMap grad(int id) {
    Node<T>& n = nodes_[id];
    if (n.ext_grad) return ConstMap(n.ext_grad, n.rows, n.cols);
    if (!n.has_grad) n.own_grad.setZero(n.rows, n.cols);
    return ConstMap(n.own_grad.data(), n.rows, n.cols);
  }
  ConstMap grad(Var<T> v) { return grad(v.id); }

  // ----- for op implementations -----

  // Appends a node whose value the op writes through out(); requires_grad follows the inputs.
  Node<T>& push(Eigen::Index rows, Eigen::Index cols, typename Node<T>::Backward bw, std::initializer_list<int> inputs,
                bool owns_value = true) {
    if (size_ == static_cast<int>(nodes_.size())) nodes_.emplace_back();
    Node<T>& n = nodes_[size_];
    n.id = size_++;
    n.rows = rows;
    n.cols = cols;
    if (owns_value) n.own_value.resize(rows, cols);
    n.ext_value = nullptr;
    n.ext_grad = nullptr;
    n.inputs.assign(inputs.begin(), inputs.end());
    n.backward = bw;
    n.has_grad = false;
    n.requires_grad = false;
    for (int in : inputs) n.requires_grad = n.requires_grad || nodes_[in].requires_grad;
    return n;
  }
  // Same with a run-time list of inputs (concat).
  Node<T>& push_inputs(Eigen::Index rows, Eigen::Index cols, typename Node<T>::Backward bw, const Var<T>* first,
                       const Var<T>* last) {
    Node<T>& n = push(rows, cols, bw, {});
    for (const Var<T>* v = first; v != last; ++v) {
      n.inputs.push_back(v->id);
      n.requires_grad = n.requires_grad || nodes_[v->id].requires_grad;
    }
    return n;
  }

  Map out(Node<T>& n) { return Map(n.own_value.data(), n.rows, n.cols); }
  Map out(Var<T> v) { return out(nodes_[v.id]); }
  Node<T>& node(int id) { return nodes_[id]; }
  const Node<T>& node(int id) const { return nodes_[id]; }

  // The gradient flowing into a node during its backward call.
  ConstMap grad_in(const Node<T>& n) const { return ConstMap(n.ext_grad ? n.ext_grad : n.own_grad.data(), n.rows, n.cols); }

  bool wants_grad(int id) const { return nodes_[id].requires_grad; }

  // Adds expr to the node's gradient (assigning on first use); no-op if it takes no gradient.
  template <class Expr>
  void accumulate(int id, const Expr& expr) {
    accumulate_with(id, [&](Map g, bool assign) {
      if (assign) g.noalias() = expr;
      else g.noalias() += expr;
    });
  }

  // Hands the node's gradient buffer to write(map, assign): assign = true means the buffer holds
  // no gradient yet and must be overwritten, otherwise added to. No-op if it takes no gradient.
  template <class Write>
  void accumulate_with(int id, Write&& write) {
    Node<T>& n = nodes_[id];
    if (!n.requires_grad) return;
    if (n.ext_grad) {
      write(Map(n.ext_grad, n.rows, n.cols), false);
    } else {
      if (!n.has_grad) n.own_grad.resize(n.rows, n.cols);
      write(Map(n.own_grad.data(), n.rows, n.cols), !n.has_grad);
    }
    n.has_grad = true;
  }

  // Adds op(a) op(b) to the node's gradient (GEMM without temporaries); no-op if it takes none.
  void accumulate_product(int id, ConstMap a, bool trans_a, ConstMap b, bool trans_b) {
    accumulate_with(id, [&](Map g, bool assign) { gemm_.run(g, a, trans_a, b, trans_b, !assign); });
  }
  Gemm<T>& gemm() { return gemm_; }

  // Lets the tape's GEMMs and column-parallel ops use the pool's threads (nullptr: one thread).
  // Results do not depend on it: every op split across threads gives each entry the bits one
  // thread gives it. The pool must outlive its use here; it is not owned.
  void set_pool(ThreadPool* pool) {
    pool_ = pool;
    gemm_.set_pool(pool);
  }
  ThreadPool* pool() const { return pool_; }

  // Calls part(begin, end) on column ranges that cover [0, cols), in parallel when the pool has
  // threads and the op touches at least kParallelEntries entries (entries = its rows x cols).
  template <class Part>
  void for_columns(Eigen::Index cols, Eigen::Index entries, Part&& part) {
    const int parts = pool_ && entries >= kParallelEntries ? int(std::min<Eigen::Index>(pool_->threads(), cols)) : 1;
    if (parts <= 1) {
      part(Eigen::Index(0), cols);
      return;
    }
    pool_->run(parts, [&](int p) {
      const PartRange r = part_range(cols, parts, p);
      if (r.end > r.begin) part(Eigen::Index(r.begin), Eigen::Index(r.end));
    });
  }
  static constexpr Eigen::Index kParallelEntries = 8192;

  void check_var(Var<T> v, const char* op) const {
    if (v.tape != this || v.id < 0 || v.id >= size_)
      throw std::invalid_argument(std::string(op) + ": variable does not belong to this tape (or the tape was reset)");
  }
  std::string shape(int id) const { return std::to_string(nodes_[id].rows) + "x" + std::to_string(nodes_[id].cols); }

 private:
  std::vector<Node<T>> nodes_;
  int size_ = 0;
  GroupMask trainable_;
  MatrixT seed_;
  ThreadPool* pool_ = nullptr;
  Gemm<T> gemm_;
};

}  // namespace cider

#pragma once
// C (+)= op(A) op(B) for column-major matrices, with op = identity or transpose.
//
// Eigen's product allocates its packing buffers on every call once they exceed its stack limit
// (128 KiB, reached by 256x256 float GEMMs); large per-call allocations cost page faults and
// break the "no heap allocation after warm-up" rule. Gemm calls the same blocked Eigen kernel
// with packing buffers it keeps between calls. Products with a unit dimension (matrix-vector,
// outer product) go through Eigen's expression path, which allocates nothing for them.
// Relies on Eigen 3.4's internal general_matrix_matrix_product; the tests pin its behaviour.
// On x86-64, Gemm<float> uses cider's own kernel (gemm_avx512.hpp) instead when the CPU runs
// AVX-512F, checked at run time: 1.3-1.4x Eigen's speed on 256-wide products, up to 2x on thin
// ones (bench_nn BM_Gemm); avx512_path() says which products take it. The kernel is compiled for
// AVX-512 in every translation unit and Gemm's members never depend on the instruction set, so
// translation units built with different -march flags agree on Gemm, Tape and everything that
// embeds them. Eigen's fallback kernel is Eigen's inline code, compiled with each translation
// unit's flags as any Eigen product is; its objects' layout is the same.

#include "cider/autodiff/gemm_avx512.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <type_traits>

namespace cider {

template <class T>
class Gemm {
 public:
  using MatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Map = Eigen::Map<MatrixT>;
  using ConstMap = Eigen::Map<const MatrixT>;

  // c = op(a) op(b) (accumulate = false) or c += op(a) op(b).
  void run(Map c, ConstMap a, bool trans_a, ConstMap b, bool trans_b, bool accumulate) {
    const Eigen::Index m = trans_a ? a.cols() : a.rows();
    const Eigen::Index k = trans_a ? a.rows() : a.cols();
    const Eigen::Index n = trans_b ? b.rows() : b.cols();
    eigen_assert((trans_b ? b.cols() : b.rows()) == k && c.rows() == m && c.cols() == n);
#if CIDER_GEMM_AVX512
    if constexpr (kFloat) {
      if (avx512_path(m, n, k)) {
        gemm_avx512::gemm(m, n, k, a.data(), a.rows(), trans_a, b.data(), b.rows(), trans_b, c.data(), c.rows(), accumulate,
                          avx512_);
        return;
      }
    }
#endif
    if (!accumulate) c.setZero();
    if (unit_or_tiny(m, n, k)) {
      small(c, a, trans_a, b, trans_b);
      return;
    }
    Blocking blocking(m, n, k);
    blocking.attach(buffer_a_, buffer_b_);
    if (!trans_a && !trans_b) kernel<Eigen::ColMajor, Eigen::ColMajor>(c, a, b, m, n, k, blocking);
    else if (trans_a && !trans_b) kernel<Eigen::RowMajor, Eigen::ColMajor>(c, a, b, m, n, k, blocking);
    else if (!trans_a && trans_b) kernel<Eigen::ColMajor, Eigen::RowMajor>(c, a, b, m, n, k, blocking);
    else kernel<Eigen::RowMajor, Eigen::RowMajor>(c, a, b, m, n, k, blocking);
  }

  // True if run() computes products of these sizes with the AVX-512 kernel on this CPU.
  static bool avx512_path(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    return kFloat && !unit_or_tiny(m, n, k) && cpu_runs_avx512();
  }

 private:
  static constexpr bool kFloat = std::is_same_v<T, float>;

  // Whether the CPU and the OS run AVX-512F code; asked once.
  static bool cpu_runs_avx512() {
#if CIDER_GEMM_AVX512
    static const bool runs = (__builtin_cpu_init(), __builtin_cpu_supports("avx512f"));
    return runs;
#else
    return false;
#endif
  }

  // Empty, matrix-vector, outer and tiny products: Eigen's expression path.
  static constexpr bool unit_or_tiny(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    return m <= 1 || n <= 1 || k <= 1 || m + n + k < 20;
  }

  using Buffer = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  class Blocking : public Eigen::internal::level3_blocking<T, T> {
   public:
    Blocking(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
      this->m_mc = m;
      this->m_nc = n;
      this->m_kc = k;
      Eigen::internal::computeProductBlockingSizes<T, T, 1, Eigen::Index>(this->m_kc, this->m_mc, this->m_nc, 1);
    }
    void attach(Buffer& a, Buffer& b) {
      const Eigen::Index size_a = this->m_kc * this->m_mc, size_b = this->m_kc * this->m_nc;
      if (a.size() < size_a) a.resize(size_a);
      if (b.size() < size_b) b.resize(size_b);
      this->m_blockA = a.data();
      this->m_blockB = b.data();
    }
  };

  template <int OrderA, int OrderB>
  static void kernel(Map& c, const ConstMap& a, const ConstMap& b, Eigen::Index m, Eigen::Index n, Eigen::Index k,
                     Blocking& blocking) {
    Eigen::internal::general_matrix_matrix_product<Eigen::Index, T, OrderA, false, T, OrderB, false, Eigen::ColMajor, 1>::run(
        m, n, k, a.data(), a.rows(), b.data(), b.rows(), c.data(), 1, c.rows(), T(1), blocking, nullptr);
  }

  static void small(Map& c, const ConstMap& a, bool trans_a, const ConstMap& b, bool trans_b) {
    if (!trans_a && !trans_b) c.noalias() += a * b;
    else if (trans_a && !trans_b) c.noalias() += a.transpose() * b;
    else if (!trans_a && trans_b) c.noalias() += a * b.transpose();
    else c.noalias() += a.transpose() * b.transpose();
  }

  Buffer buffer_a_, buffer_b_;
  gemm_avx512::Workspace avx512_;  // held on every target and CPU: the layout is the same everywhere
};

}  // namespace cider

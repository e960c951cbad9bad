#pragma once
// C (+)= op(A) op(B) for column-major matrices, with op = identity or transpose.
//
// Eigen's product allocates its packing buffers on every call once they exceed its stack limit
// (128 KiB, reached by 256x256 float GEMMs); large per-call allocations cost page faults and
// break the "no heap allocation after warm-up" rule. Gemm calls the same blocked Eigen kernel
// with packing buffers it keeps between calls. Products with a unit dimension (matrix-vector,
// outer product) go through Eigen's expression path, which allocates nothing for them.
// Relies on Eigen 3.4's internal general_matrix_matrix_product; the tests pin its behaviour.
// On x86-64, Gemm<float> uses one of cider's own kernels instead, chosen at run time by what the
// CPU runs: gemm_avx512.hpp with AVX-512F (1.3-1.4x Eigen's speed on 256-wide products, up to 2x
// on thin ones), else gemm_avx2.hpp with AVX2 and FMA (bench_nn BM_Gemm, docs/performance.md);
// kernel_for() says which products take which. Each kernel is compiled for its instruction set in
// every translation unit and Gemm's members never depend on it, so translation units built with
// different -march flags agree on Gemm, Tape and everything that embeds them. Eigen's kernel is
// Eigen's inline code, compiled with each translation unit's flags as any Eigen product is; its
// objects' layout is the same.

#include "cider/autodiff/gemm_avx2.hpp"
#include "cider/autodiff/gemm_avx512.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <stdexcept>
#include <type_traits>

namespace cider {

// The kernels Gemm can run a product with.
enum class GemmKernel { eigen, avx2, avx512 };

template <class T>
class Gemm {
 public:
  using MatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Map = Eigen::Map<MatrixT>;
  using ConstMap = Eigen::Map<const MatrixT>;

  // c = op(a) op(b) (accumulate = false) or c += op(a) op(b), with the kernel kernel_for() names.
  void run(Map c, ConstMap a, bool trans_a, ConstMap b, bool trans_b, bool accumulate) {
    const Eigen::Index m = trans_a ? a.cols() : a.rows(), k = trans_a ? a.rows() : a.cols();
    const Eigen::Index n = trans_b ? b.rows() : b.cols();
    run(kernel_for(m, n, k), c, a, trans_a, b, trans_b, accumulate);
  }

  // The same with the given kernel, which the CPU must run (cpu_runs()) and the scalar type use
  // (only float has cider's kernels); products too small for a kernel go to Eigen's expression
  // path whatever it is. For tests and benchmarks that compare the kernels.
  void run(GemmKernel which, Map c, ConstMap a, bool trans_a, ConstMap b, bool trans_b, bool accumulate) {
    const Eigen::Index m = trans_a ? a.cols() : a.rows();
    const Eigen::Index k = trans_a ? a.rows() : a.cols();
    const Eigen::Index n = trans_b ? b.rows() : b.cols();
    eigen_assert((trans_b ? b.cols() : b.rows()) == k && c.rows() == m && c.cols() == n);
    if (!cpu_runs(which) || (which != GemmKernel::eigen && !kFloat))
      throw std::invalid_argument("Gemm::run: this kernel is not available for this scalar type on this CPU");
    if (which != GemmKernel::eigen && !unit_or_tiny(m, n, k)) {
      if constexpr (kFloat) {
#if CIDER_GEMM_AVX512 && CIDER_GEMM_AVX2
        if (which == GemmKernel::avx512)
          gemm_avx512::gemm(m, n, k, a.data(), a.rows(), trans_a, b.data(), b.rows(), trans_b, c.data(), c.rows(), accumulate,
                            simd_);
        else
          gemm_avx2::gemm(m, n, k, a.data(), a.rows(), trans_a, b.data(), b.rows(), trans_b, c.data(), c.rows(), accumulate,
                          simd_);
        return;
#endif
      }
    }
    if (!accumulate) c.setZero();
    if (unit_or_tiny(m, n, k)) {
      small(c, a, trans_a, b, trans_b);
      return;
    }
    Blocking blocking(m, n, k);
    blocking.attach(buffer_a_, buffer_b_);
    if (!trans_a && !trans_b) eigen_kernel<Eigen::ColMajor, Eigen::ColMajor>(c, a, b, m, n, k, blocking);
    else if (trans_a && !trans_b) eigen_kernel<Eigen::RowMajor, Eigen::ColMajor>(c, a, b, m, n, k, blocking);
    else if (!trans_a && trans_b) eigen_kernel<Eigen::ColMajor, Eigen::RowMajor>(c, a, b, m, n, k, blocking);
    else eigen_kernel<Eigen::RowMajor, Eigen::RowMajor>(c, a, b, m, n, k, blocking);
  }

  // The kernel run() computes products of these sizes with on this CPU: the widest of cider's
  // kernels the CPU runs, for float products that are not unit or tiny; Eigen's otherwise.
  static GemmKernel kernel_for(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    if (!kFloat || unit_or_tiny(m, n, k)) return GemmKernel::eigen;
    if (cpu_runs(GemmKernel::avx512)) return GemmKernel::avx512;
    if (cpu_runs(GemmKernel::avx2)) return GemmKernel::avx2;
    return GemmKernel::eigen;
  }

  // Whether this CPU and its OS run the kernel's instructions; asked once per kernel.
  static bool cpu_runs(GemmKernel which) {
#if CIDER_GEMM_AVX512 && CIDER_GEMM_AVX2
    static const bool avx512 = (__builtin_cpu_init(), __builtin_cpu_supports("avx512f"));
    static const bool avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"));
    switch (which) {
      case GemmKernel::avx512: return avx512;
      case GemmKernel::avx2: return avx2;
      case GemmKernel::eigen: return true;
    }
#endif
    return which == GemmKernel::eigen;
  }

 private:
  static constexpr bool kFloat = std::is_same_v<T, float>;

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
  static void eigen_kernel(Map& c, const ConstMap& a, const ConstMap& b, Eigen::Index m, Eigen::Index n, Eigen::Index k,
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
  packed_gemm::Workspace simd_;  // cider's kernels' buffers, held on every target and CPU: the layout is the same everywhere
};

}  // namespace cider

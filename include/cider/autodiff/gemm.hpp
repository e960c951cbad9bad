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
// cider's two kernels give the same bits on every shape: they share the blocking (kc depends on k
// alone) and the packing, and each entry of C is, per block of kc inner indices, a chain of FMAs in
// index order started from zero, then added to C; only the register tile differs. Eigen's kernel
// blocks and sums in its own order, so its bits differ from theirs.

#include "cider/autodiff/gemm_avx2.hpp"
#include "cider/autodiff/gemm_avx512.hpp"
#include "cider/core/thread_pool.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <stdexcept>
#include <type_traits>
#include <vector>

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
        last_kernel_ = which;
        const T* ad = a.data();
        const T* bd = b.data();
        T* cd = c.data();
        const Eigen::Index lda = a.rows(), ldb = b.rows(), ldc = c.rows();
        auto product = [&](Eigen::Index rows, Eigen::Index cols, const T* ap, const T* bp, T* cp, packed_gemm::Workspace& ws) {
          if (which == GemmKernel::avx512) gemm_avx512::gemm(rows, cols, k, ap, lda, trans_a, bp, ldb, trans_b, cp, ldc, accumulate, ws);
          else gemm_avx2::gemm(rows, cols, k, ap, lda, trans_a, bp, ldb, trans_b, cp, ldc, accumulate, ws);
        };
        const int parts = parts_for(m, n, k);
        last_parts_ = parts;
        if (parts == 1) {
          product(m, n, ad, bd, cd, simd_);
          return;
        }
        // Each part computes whole rows or whole columns of C, every entry as one thread would.
        const bool by_columns = n >= m;
        pool_->run(parts, [&](int p) {
          packed_gemm::Workspace& ws = p == 0 ? simd_ : part_ws_[std::size_t(p - 1)];
          if (by_columns) {
            const PartRange r = part_range(n, parts, p, kColumnAlign);
            if (r.end > r.begin)
              product(m, r.end - r.begin, ad, trans_b ? bd + r.begin : bd + r.begin * ldb, cd + r.begin * ldc, ws);
          } else {
            const PartRange r = part_range(m, parts, p, kRowAlign);
            if (r.end > r.begin) product(r.end - r.begin, n, trans_a ? ad + r.begin * lda : ad + r.begin, bd, cd + r.begin, ws);
          }
        });
        return;
#endif
      }
    }
    last_kernel_ = GemmKernel::eigen;
    last_parts_ = 1;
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

  // Splits the products of cider's kernels that are large enough across the pool's threads, by
  // whole rows or whole columns of C, so that every entry has the bits one thread gives it (Eigen's
  // kernel and the expression path stay on the calling thread). nullptr: one thread. The pool
  // must outlive its use here; it is not owned.
  void set_pool(ThreadPool* pool) {
    pool_ = pool;
    const std::size_t workers = pool ? std::size_t(pool->threads() - 1) : 0;
    if (part_ws_.size() < workers) part_ws_.resize(workers);
  }
  ThreadPool* pool() const { return pool_; }

  // How many parts a product of these sizes is split into with the pool set (1 without one).
  int parts_for(Eigen::Index m, Eigen::Index n, Eigen::Index k) const {
    if (!pool_ || pool_->threads() < 2 || double(m) * double(n) * double(k) < kParallelMin) return 1;
    const Eigen::Index units = n >= m ? n / kColumnAlign : m / kRowAlign;
    return int(std::clamp<Eigen::Index>(units, 1, pool_->threads()));
  }
  // The number of parts the last product was split into.
  int last_parts() const { return last_parts_; }

  // The kernel that computed the last product (Eigen's for products on its expression path); for
  // tests, since cider's kernels give the same bits (below).
  GemmKernel last_kernel() const { return last_kernel_; }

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
  // Products of fewer multiply-adds stay on one thread (a split costs ~1 us). Whether a split
  // pays depends less on one product than on the whole update: an operand another core wrote
  // costs ~10x a local one to read, so an update pays when most of its operations split alike
  // (128-wide networks, batch 256: a stage 0.67x one thread's time) and loses when its
  // operations are small (64-wide, batch 128: 1.5x); docs/performance.md.
  static constexpr double kParallelMin = 1 << 17;
  static constexpr Eigen::Index kColumnAlign = 12, kRowAlign = 32;  // whole register tiles of both kernels

  GemmKernel last_kernel_ = GemmKernel::eigen;
  int last_parts_ = 1;
  ThreadPool* pool_ = nullptr;
  std::vector<packed_gemm::Workspace> part_ws_;  // the workers' packing buffers
  packed_gemm::Workspace simd_;  // cider's kernels' buffers, held on every target and CPU: the layout is the same everywhere
};

}  // namespace cider

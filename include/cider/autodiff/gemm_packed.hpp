#pragma once
// The cache-blocked driver shared by cider's single-precision GEMM kernels (gemm_avx512.hpp,
// gemm_avx2.hpp): C (+)= op(A) op(B), all column-major.
//
// Contract: m, n, k >= 1; op(A) is m x k, op(B) is k x n; C (m x n, leading dimension ldc) must
// not overlap A or B; add = false overwrites C (it is never read), add = true adds to it.
// Allocates only when a product needs larger packing buffers than any earlier one.
//
// Scheme: for each block of kc inner indices, op(B) is packed into panels of Kernel::kNr columns
// and op(A) into panels of Kernel::kMr rows; missing rows and columns are packed as zeros. Panel q
// (starting at vector q) holds, for each inner index p, its w entries at dst[q kc + p w]: w is a
// full panel's width for every panel but the last, whose width is Kernel::a_width(rows) (kMr or
// kMr / 2) or Kernel::b_width(columns) (kNr, 2 kNr / 3 or kNr / 3). One A panel times one B
// panel is one tile of C. The Kernel supplies, all static:
//   kMr, kNr, kLanes                   the register tile's rows and columns, floats per vector
//   a_width(rows), b_width(cols)       a packed panel's width
//   copy_lanes(src, available, count, dst)
//                                      dst[0, count) = src[0, available) then zeros (count <= kLanes)
//   transpose_block(src, ld, vectors, np, dst, stride, count)
//                                      the kLanes x kLanes transpose of min(vectors, kLanes) vectors of
//                                      np floats at src + i ld; entry p of each at dst + p stride
//   micro_kernel<MV, NR>(kc, a_panel, b_panel, c, ldc, rows, cols, add)
//                                      a tile of at most MV kMr / 2 rows and NR columns
// run() and its helpers are always inlined into the kernel's entry point (which carries the
// kernel's target attribute), so they are compiled for the kernel's instruction set.

#include <Eigen/Core>

#include <algorithm>

namespace cider {
namespace packed_gemm {

using Index = Eigen::Index;

// The packing buffers, kept between calls. Its layout is the same on every target.
struct Workspace {
  Eigen::Matrix<float, Eigen::Dynamic, 1> a, b;
};

constexpr Index kKc = 256;   // inner indices per packed block: a B panel stays in L1
constexpr Index kMc = 256;   // rows per packed A block (256 KiB at kc = 256): stays in L2
constexpr Index kNc = 3072;  // columns per packed B block

// Packs count vectors whose entries for one inner index are contiguous (vector i, index p is
// src[i + p ld]) into panels of Panel vectors. Eight panels at a time, one inner index after the
// other: long sequential reads, and few enough write streams (panels lie a multiple of 4 KiB
// apart) for the L1's associativity.
template <class Kernel, int Panel, int (*Width)(Index)>
__attribute__((always_inline)) inline void pack_contiguous(const float* src, Index ld, Index count, Index kc, float* dst) {
  constexpr Index kGroup = 8 * Panel;
  for (Index q0 = 0; q0 < count; q0 += kGroup)
    for (Index p = 0; p < kc; ++p)
      for (Index q = q0; q < std::min(count, q0 + kGroup); q += Panel) {
        const Index vectors = std::min<Index>(Panel, count - q);
        const int w = Width(vectors);
        float* d = dst + q * kc + p * w;
        for (int g = 0; g < w; g += Kernel::kLanes)
          Kernel::copy_lanes(src + q + g + p * ld, vectors - g, std::min(Kernel::kLanes, w - g), d + g);
      }
}

// Packs count vectors stored along the inner index (vector i, index p is src[p + i ld]) into
// panels of Panel vectors, through kLanes x kLanes transposes.
template <class Kernel, int Panel, int (*Width)(Index)>
__attribute__((always_inline)) inline void pack_transposed(const float* src, Index ld, Index count, Index kc, float* dst) {
  constexpr Index kLanes = Kernel::kLanes;
  for (Index q = 0; q < count; q += Panel) {
    const Index vectors = std::min<Index>(Panel, count - q);
    const int w = Width(vectors);
    for (Index g = 0; g < w; g += kLanes)
      for (Index p0 = 0; p0 < kc; p0 += kLanes)
        Kernel::transpose_block(src + p0 + (q + g) * ld, ld, vectors - g, std::min(kLanes, kc - p0), dst + q * kc + p0 * w + g, w,
                                std::min<Index>(kLanes, w - g));
  }
}

// One tile of C (rows x cols, at most kMr x NR) (+)= A panel * B panel.
template <class Kernel, int NR>
__attribute__((always_inline)) inline void tile_of_width(Index kc, const float* a, const float* b, float* c, Index ldc,
                                                         Index rows, Index cols, bool add) {
  if (rows > Kernel::kMr / 2) Kernel::template micro_kernel<2, NR>(kc, a, b, c, ldc, rows, cols, add);
  else Kernel::template micro_kernel<1, NR>(kc, a, b, c, ldc, rows, cols, add);
}

// One tile of C (rows x cols, at most kMr x kNr), with the narrowest micro-kernel that holds it.
template <class Kernel>
__attribute__((always_inline)) inline void tile(Index kc, const float* a, const float* b, float* c, Index ldc, Index rows,
                                                Index cols, bool add) {
  constexpr int kNr = Kernel::kNr;
  static_assert(Kernel::kMr % 2 == 0 && kNr % 3 == 0, "tiles of half the rows and a third of the columns");
  const int w = Kernel::b_width(cols);
  if (w == kNr) tile_of_width<Kernel, kNr>(kc, a, b, c, ldc, rows, cols, add);
  else if (w == 2 * kNr / 3) tile_of_width<Kernel, 2 * kNr / 3>(kc, a, b, c, ldc, rows, cols, add);
  else tile_of_width<Kernel, kNr / 3>(kc, a, b, c, ldc, rows, cols, add);
}

// A is m x k (or k x m if trans_a) with leading dimension lda, B is k x n (or n x k if trans_b)
// with leading dimension ldb.
template <class Kernel>
__attribute__((always_inline)) inline void run(Index m, Index n, Index k, const float* a, Index lda, bool trans_a,
                                               const float* b, Index ldb, bool trans_b, float* c, Index ldc, bool add,
                                               Workspace& ws) {
  constexpr int kMr = Kernel::kMr, kNr = Kernel::kNr;
  static_assert(kMc % kMr == 0 && kNc % kNr == 0, "blocks hold whole panels");
  // Even blocks of at most 1.25 kKc inner indices (262 and 300 in one block, 512 in two of 256).
  const Index k_blocks = (k + kKc + kKc / 4 - 1) / (kKc + kKc / 4);
  const Index kc_max = (k + k_blocks - 1) / k_blocks;
  const Index mc_max = std::min(kMc, (m + kMr - 1) / kMr * kMr), nc_max = std::min(kNc, (n + kNr - 1) / kNr * kNr);
  if (ws.a.size() < kc_max * mc_max) ws.a.resize(kc_max * mc_max);
  if (ws.b.size() < kc_max * nc_max) ws.b.resize(kc_max * nc_max);
  float* const pa = ws.a.data();
  float* const pb = ws.b.data();

  for (Index jc = 0; jc < n; jc += kNc) {
    const Index nc = std::min(kNc, n - jc);
    for (Index pc = 0; pc < k; pc += kc_max) {
      const Index kc = std::min(kc_max, k - pc);
      const bool add_block = add || pc > 0;
      // op(B)(p, j) is b[p + j ldb], or b[j + p ldb] if trans_b.
      if (trans_b) pack_contiguous<Kernel, kNr, &Kernel::b_width>(b + jc + pc * ldb, ldb, nc, kc, pb);
      else pack_transposed<Kernel, kNr, &Kernel::b_width>(b + pc + jc * ldb, ldb, nc, kc, pb);
      for (Index ic = 0; ic < m; ic += kMc) {
        const Index mc = std::min(kMc, m - ic);
        // op(A)(i, p) is a[i + p lda], or a[p + i lda] if trans_a.
        if (trans_a) pack_transposed<Kernel, kMr, &Kernel::a_width>(a + pc + ic * lda, lda, mc, kc, pa);
        else pack_contiguous<Kernel, kMr, &Kernel::a_width>(a + ic + pc * lda, lda, mc, kc, pa);
        for (Index j = 0; j < nc; j += kNr) {
          const Index cols = std::min<Index>(kNr, nc - j);
          for (Index i = 0; i < mc; i += kMr)
            tile<Kernel>(kc, pa + i * kc, pb + j * kc, c + (ic + i) + (jc + j) * ldc, ldc, std::min<Index>(kMr, mc - i), cols,
                         add_block);
        }
      }
    }
  }
}

}  // namespace packed_gemm
}  // namespace cider

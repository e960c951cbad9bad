#pragma once
// Single-precision GEMM with an AVX-512 micro-kernel: C (+)= op(A) op(B), all column-major.
//
// Contract: m, n, k >= 1 (Gemm sends smaller products elsewhere); op(A) is m x k, op(B) is
// k x n; C (m x n, leading dimension ldc) must not overlap A or B; add = false overwrites C
// (it is never read), add = true adds to it.
// Allocates only when a product needs larger packing buffers than any earlier one.
//
// Scheme (the usual cache-blocked layout): for each block of kc inner indices, op(B) is packed
// into panels of kNr columns, row after row (kNr floats per k index), and op(A) into panels of
// kMr rows, column after column (kMr floats per k index); missing rows and columns are packed
// as zeros. The micro-kernel keeps a 32 x 12 tile of C in 24 zmm registers and, per k index,
// loads two vectors of the A panel and broadcasts the 12 values of the B panel. Edge tiles use
// narrower instantiations (16 rows, 4 or 8 columns) and masked loads/stores of C. Operands
// whose packing order runs across their storage order are packed through 16 x 16 transposes.
//
// Every function is compiled for AVX-512F (target attribute), whatever the including translation
// unit's flags, so all translation units share one definition; call gemm() only on a CPU that
// runs AVX-512F (Gemm checks). The kernel exists on x86-64 only (CIDER_GEMM_AVX512 is 1 there,
// 0 elsewhere); Workspace exists everywhere, so Gemm's layout does not depend on the target.

#include <Eigen/Core>

#include <algorithm>

namespace cider {
namespace gemm_avx512 {

using Index = Eigen::Index;

// The packing buffers, kept between calls.
struct Workspace {
  Eigen::Matrix<float, Eigen::Dynamic, 1> a, b;
};

}  // namespace gemm_avx512
}  // namespace cider

#if defined(__x86_64__)
#define CIDER_GEMM_AVX512 1

#include <immintrin.h>

// The intrinsics below need AVX-512F only.
#define CIDER_AVX512_TARGET __attribute__((target("avx512f")))

#ifndef __clang__  // GCC 12 reports false (maybe-)uninitialized warnings inside its AVX-512 intrinsics
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace cider {
namespace gemm_avx512 {

constexpr int kMr = 32;   // rows of the register tile (two zmm vectors)
constexpr int kNr = 12;   // columns of the register tile
constexpr Index kKc = 256;   // inner indices per packed block: a 12-column B panel (12 KiB) stays in L1
constexpr Index kMc = 256;   // rows per packed A block (256 KiB at kc = 256): stays in L2
constexpr Index kNc = 3072;  // columns per packed B block

CIDER_AVX512_TARGET inline __mmask16 lanes(Index count) {
  return count >= 16 ? __mmask16(0xffff) : __mmask16((1u << count) - 1u);
}

// In-place transpose of the 16 x 16 block held row by row in r[0..15].
CIDER_AVX512_TARGET inline void transpose16(__m512 r[16]) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {  // 32-bit interleave of row pairs, within 128-bit lanes
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  // 64-bit interleave: s[4b + c] holds, in 128-bit lane L, rows 4b..4b+3 of column 4L + c.
  __m512 s[16];
  for (int b = 0; b < 4; ++b) {
    const __m512d lo0 = _mm512_castps_pd(t[4 * b]), lo1 = _mm512_castps_pd(t[4 * b + 2]);
    const __m512d hi0 = _mm512_castps_pd(t[4 * b + 1]), hi1 = _mm512_castps_pd(t[4 * b + 3]);
    s[4 * b + 0] = _mm512_castpd_ps(_mm512_unpacklo_pd(lo0, lo1));
    s[4 * b + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(lo0, lo1));
    s[4 * b + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(hi0, hi1));
    s[4 * b + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(hi0, hi1));
  }
  // Gather lane L of s[c], s[4 + c], s[8 + c], s[12 + c] into output row 4L + c.
  for (int c = 0; c < 4; ++c) {
    const __m512 q0 = _mm512_shuffle_f32x4(s[c], s[4 + c], 0x44);    // s[c].0 s[c].1 s[4+c].0 s[4+c].1
    const __m512 q1 = _mm512_shuffle_f32x4(s[c], s[4 + c], 0xee);    // lanes 2, 3
    const __m512 q2 = _mm512_shuffle_f32x4(s[8 + c], s[12 + c], 0x44);
    const __m512 q3 = _mm512_shuffle_f32x4(s[8 + c], s[12 + c], 0xee);
    r[c] = _mm512_shuffle_f32x4(q0, q2, 0x88);
    r[4 + c] = _mm512_shuffle_f32x4(q0, q2, 0xdd);
    r[8 + c] = _mm512_shuffle_f32x4(q1, q3, 0x88);
    r[12 + c] = _mm512_shuffle_f32x4(q1, q3, 0xdd);
  }
}

// Packed panel width for a panel of count rows of A (at most kMr) or columns of B (at most kNr).
CIDER_AVX512_TARGET inline int a_width(Index rows) { return rows > 16 ? 32 : 16; }
CIDER_AVX512_TARGET inline int b_width(Index cols) { return cols > 8 ? 12 : cols > 4 ? 8 : 4; }

// Packing: count rows of op(A) (Panel = kMr, Width = a_width) or columns of op(B) (Panel = kNr,
// Width = b_width) for kc inner indices, into panels of Panel vectors; panel q (starting at
// vector q) holds, for each inner index p, its w = Width(vectors in the panel) entries at
// dst[q kc + p w], zero beyond the last vector. Every panel but the last has w = Panel.

// For vectors whose entries for one inner index are contiguous: vector i, index p is src[i + p ld].
// Eight panels at a time, one inner index after the other: long sequential reads, and few
// enough write streams (panels lie a multiple of 4 KiB apart) for the L1's associativity.
template <int Panel, int (*Width)(Index)>
CIDER_AVX512_TARGET void pack_contiguous(const float* src, Index ld, Index count, Index kc, float* dst) {
  constexpr Index kGroup = 8 * Panel;
  for (Index q0 = 0; q0 < count; q0 += kGroup)
    for (Index p = 0; p < kc; ++p)
      for (Index q = q0; q < std::min(count, q0 + kGroup); q += Panel) {
        const Index vectors = std::min<Index>(Panel, count - q);
        const int w = Width(vectors);
        float* d = dst + q * kc + p * w;
        for (int g = 0; g < w; g += 16)
          _mm512_mask_storeu_ps(d + g, lanes(w - g), _mm512_maskz_loadu_ps(lanes(vectors - g), src + q + g + p * ld));
      }
}

// For vectors stored along the inner index: vector i, index p is src[p + i ld]. Transposes
// 16 x 16 blocks.
template <int Panel, int (*Width)(Index)>
CIDER_AVX512_TARGET void pack_transposed(const float* src, Index ld, Index count, Index kc, float* dst) {
  for (Index q = 0; q < count; q += Panel) {
    const Index vectors = std::min<Index>(Panel, count - q);
    const int w = Width(vectors);
    for (int g = 0; g < w; g += 16) {
      const __mmask16 out = lanes(w - g);
      for (Index p0 = 0; p0 < kc; p0 += 16) {
        const Index np = std::min<Index>(16, kc - p0);
        const __mmask16 in = lanes(np);
        __m512 r[16];
        for (int i = 0; i < 16; ++i)
          r[i] = g + i < vectors ? _mm512_maskz_loadu_ps(in, src + p0 + (q + g + i) * ld) : _mm512_setzero_ps();
        transpose16(r);
        for (Index p = 0; p < np; ++p) _mm512_mask_storeu_ps(dst + q * kc + (p0 + p) * w + g, out, r[p]);
      }
    }
  }
}

// C tile (rows x cols, at most 16 MV x NR) (+)= A panel (16 MV x kc) * B panel (kc x NR).
template <int MV, int NR>
CIDER_AVX512_TARGET void micro_kernel(Index kc, const float* a, const float* b, float* c, Index ldc, Index rows, Index cols,
                                      bool add) {
  __m512 acc[NR][MV];
#pragma GCC unroll 12
  for (int j = 0; j < NR; ++j)
#pragma GCC unroll 2
    for (int v = 0; v < MV; ++v) acc[j][v] = _mm512_setzero_ps();
  for (Index p = 0; p < kc; ++p, a += 16 * MV, b += NR) {
    __m512 av[MV];
#pragma GCC unroll 2
    for (int v = 0; v < MV; ++v) av[v] = _mm512_loadu_ps(a + 16 * v);
#pragma GCC unroll 12
    for (int j = 0; j < NR; ++j) {
      const __m512 bj = _mm512_set1_ps(b[j]);
#pragma GCC unroll 2
      for (int v = 0; v < MV; ++v) acc[j][v] = _mm512_fmadd_ps(av[v], bj, acc[j][v]);
    }
  }
  __mmask16 mask[MV];
  for (int v = 0; v < MV; ++v) mask[v] = lanes(rows - 16 * v);
#pragma GCC unroll 12
  for (int j = 0; j < NR; ++j) {
    if (j >= cols) break;
    float* cj = c + j * ldc;
#pragma GCC unroll 2
    for (int v = 0; v < MV; ++v) {
      const __m512 sum = add ? _mm512_add_ps(acc[j][v], _mm512_maskz_loadu_ps(mask[v], cj + 16 * v)) : acc[j][v];
      _mm512_mask_storeu_ps(cj + 16 * v, mask[v], sum);
    }
  }
}

// C (m x n, ldc) (+)= op(A) op(B); A is m x k (or k x m if trans_a) with leading dimension lda,
// B is k x n (or n x k if trans_b) with leading dimension ldb.
CIDER_AVX512_TARGET inline void gemm(Index m, Index n, Index k, const float* a, Index lda, bool trans_a, const float* b,
                                     Index ldb, bool trans_b, float* c, Index ldc, bool add, Workspace& ws) {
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
      if (trans_b) pack_contiguous<kNr, b_width>(b + jc + pc * ldb, ldb, nc, kc, pb);
      else pack_transposed<kNr, b_width>(b + pc + jc * ldb, ldb, nc, kc, pb);
      for (Index ic = 0; ic < m; ic += kMc) {
        const Index mc = std::min(kMc, m - ic);
        // op(A)(i, p) is a[i + p lda], or a[p + i lda] if trans_a.
        if (trans_a) pack_transposed<kMr, a_width>(a + pc + ic * lda, lda, mc, kc, pa);
        else pack_contiguous<kMr, a_width>(a + ic + pc * lda, lda, mc, kc, pa);
        for (Index j = 0; j < nc; j += kNr) {
          const Index cols = std::min<Index>(kNr, nc - j);
          const float* bj = pb + j * kc;
          for (Index i = 0; i < mc; i += kMr) {
            const Index rows = std::min<Index>(kMr, mc - i);
            const float* ai = pa + i * kc;
            float* cij = c + (ic + i) + (jc + j) * ldc;
            const bool wide = rows > 16;
            switch (b_width(cols)) {
              case 12: (wide ? micro_kernel<2, 12> : micro_kernel<1, 12>)(kc, ai, bj, cij, ldc, rows, cols, add_block); break;
              case 8: (wide ? micro_kernel<2, 8> : micro_kernel<1, 8>)(kc, ai, bj, cij, ldc, rows, cols, add_block); break;
              default: (wide ? micro_kernel<2, 4> : micro_kernel<1, 4>)(kc, ai, bj, cij, ldc, rows, cols, add_block); break;
            }
          }
        }
      }
    }
  }
}

}  // namespace gemm_avx512
}  // namespace cider

#ifndef __clang__
#pragma GCC diagnostic pop
#endif
#undef CIDER_AVX512_TARGET
#else
#define CIDER_GEMM_AVX512 0
#endif

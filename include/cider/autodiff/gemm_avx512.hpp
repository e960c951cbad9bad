#pragma once
// Single-precision GEMM with an AVX-512 micro-kernel: C (+)= op(A) op(B), all column-major, with
// the contract of packed_gemm::run (gemm_packed.hpp), whose cache blocking it uses.
//
// The pieces: op(B) is packed into panels of kNr columns, row after row (kNr floats per k index),
// and op(A) into panels of kMr rows, column after column (kMr floats per k index); missing rows
// and columns are packed as zeros. The micro-kernel keeps a 32 x 12 tile of C in 24 zmm registers
// and, per k index, loads two vectors of the A panel and broadcasts the 12 values of the B panel.
// Edge tiles use narrower instantiations (16 rows, 4 or 8 columns) and masked loads/stores of C.
// Operands whose packing order runs across their storage order are packed through 16 x 16
// transposes.
//
// Every function is compiled for AVX-512F (target attribute), whatever the including translation
// unit's flags, so all translation units share one definition; call gemm() only on a CPU that
// runs AVX-512F (Gemm checks). The kernel exists on x86-64 only (CIDER_GEMM_AVX512 is 1 there,
// 0 elsewhere); Workspace exists everywhere, so Gemm's layout does not depend on the target.

#include "cider/autodiff/gemm_packed.hpp"

#include <Eigen/Core>

#include <algorithm>

namespace cider {
namespace gemm_avx512 {

using Index = Eigen::Index;
using Workspace = packed_gemm::Workspace;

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

// The pieces packed_gemm::run needs (gemm_packed.hpp lists them).
struct Kernel {
  static constexpr int kMr = 32;  // rows of the register tile (two zmm vectors)
  static constexpr int kNr = 12;  // columns of the register tile

  // Packed panel width for a panel of count rows of A (at most kMr) or columns of B (at most kNr).
  CIDER_AVX512_TARGET static int a_width(Index rows) { return rows > 16 ? 32 : 16; }
  CIDER_AVX512_TARGET static int b_width(Index cols) { return cols > 8 ? 12 : cols > 4 ? 8 : 4; }

  static constexpr int kLanes = 16;  // floats per vector

  // dst[0, count) = src[0, available) followed by zeros; count <= kLanes.
  CIDER_AVX512_TARGET static void copy_lanes(const float* src, Index available, Index count, float* dst) {
    _mm512_mask_storeu_ps(dst, lanes(count), _mm512_maskz_loadu_ps(lanes(available), src));
  }

  // Loads min(vectors, 16) vectors of np <= 16 floats (vector i at src + i ld; zeros beyond),
  // transposes them, and stores entry p of each (count <= 16 lanes) at dst + p stride.
  CIDER_AVX512_TARGET static void transpose_block(const float* src, Index ld, Index vectors, Index np, float* dst, Index stride,
                                                  Index count) {
    const __mmask16 in = lanes(np), out = lanes(count);
    __m512 r[16];
    for (int i = 0; i < 16; ++i) r[i] = i < vectors ? _mm512_maskz_loadu_ps(in, src + i * ld) : _mm512_setzero_ps();
    transpose16(r);
    for (Index p = 0; p < np; ++p) _mm512_mask_storeu_ps(dst + p * stride, out, r[p]);
  }

  // C tile (rows x cols, at most 16 MV x NR) (+)= A panel (16 MV x kc) * B panel (kc x NR).
  template <int MV, int NR>
  CIDER_AVX512_TARGET static void micro_kernel(Index kc, const float* a, const float* b, float* c, Index ldc, Index rows,
                                               Index cols, bool add) {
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
};

// C (m x n, ldc) (+)= op(A) op(B); A is m x k (or k x m if trans_a) with leading dimension lda,
// B is k x n (or n x k if trans_b) with leading dimension ldb.
CIDER_AVX512_TARGET inline void gemm(Index m, Index n, Index k, const float* a, Index lda, bool trans_a, const float* b,
                                     Index ldb, bool trans_b, float* c, Index ldc, bool add, Workspace& ws) {
  packed_gemm::run<Kernel>(m, n, k, a, lda, trans_a, b, ldb, trans_b, c, ldc, add, ws);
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

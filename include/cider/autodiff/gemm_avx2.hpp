#pragma once
// Single-precision GEMM with an AVX2 + FMA micro-kernel: C (+)= op(A) op(B), all column-major,
// with the contract of packed_gemm::run (gemm_packed.hpp), whose cache blocking it uses. For the
// CPUs without AVX-512 (most desktop and embedded x86-64 parts, AMD before Zen 4).
//
// The pieces: op(B) is packed into panels of kNr columns (kNr floats per k index) and op(A) into
// panels of kMr rows (kMr floats per k index); missing rows and columns are packed as zeros. The
// micro-kernel keeps a 16 x 6 tile of C in 12 ymm registers and, per k index, loads two vectors
// of the A panel and broadcasts the 6 values of the B panel. Edge tiles use narrower
// instantiations (8 rows, 4 or 2 columns) and partial loads and stores of C. Operands whose packing
// order runs across their storage order are packed through 8 x 8 transposes.
//
// Every function is compiled for AVX2 and FMA (target attribute), whatever the including
// translation unit's flags; call gemm() only on a CPU that runs both (Gemm checks). x86-64 only
// (CIDER_GEMM_AVX2 is 1 there, 0 elsewhere).

#include "cider/autodiff/gemm_packed.hpp"

#include <Eigen/Core>

#include <algorithm>

#if defined(__x86_64__)
#define CIDER_GEMM_AVX2 1

#include <immintrin.h>

#define CIDER_AVX2_TARGET __attribute__((target("avx2,fma")))

namespace cider {
namespace gemm_avx2 {

using Index = Eigen::Index;
using Workspace = packed_gemm::Workspace;

// The first min(count, 8) lanes (none if count <= 0), as a mask for maskload.
CIDER_AVX2_TARGET inline __m256i lanes(Index count) {
  const int n = static_cast<int>(std::clamp<Index>(count, 0, 8));
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

// The first count lanes of v (all of them if count >= 8) stored at dst. Plain stores of 4, 2 and
// 1 lanes: with masked stores (vmaskmovps) the packing of thin shapes made them 0.43-0.79x
// Eigen's speed on a Zen 3 core (docs/performance.md).
CIDER_AVX2_TARGET inline void store_first(float* dst, Index count, __m256 v) {
  if (count >= 8) {
    _mm256_storeu_ps(dst, v);
    return;
  }
  __m128 part = _mm256_castps256_ps128(v);
  if (count >= 4) {
    _mm_storeu_ps(dst, part);
    dst += 4;
    count -= 4;
    part = _mm256_extractf128_ps(v, 1);
  }
  if (count >= 2) {
    _mm_storel_pi(reinterpret_cast<__m64*>(dst), part);
    dst += 2;
    count -= 2;
    part = _mm_movehl_ps(part, part);
  }
  if (count >= 1) _mm_store_ss(dst, part);
}

// The first count floats at src (all 8 if count >= 8), zeros in the other lanes.
CIDER_AVX2_TARGET inline __m256 load_first(const float* src, Index count) {
  return count >= 8 ? _mm256_loadu_ps(src) : _mm256_maskload_ps(src, lanes(count));
}

// In-place transpose of the 8 x 8 block held row by row in r[0..7].
CIDER_AVX2_TARGET inline void transpose8(__m256 r[8]) {
  __m256 t[8], s[8];
  for (int i = 0; i < 8; i += 2) {  // 32-bit interleave of row pairs, within 128-bit lanes
    t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
  }
  // s[4h + c], in 128-bit lane L: rows 4h..4h+3 of column 4L + c.
  for (int h = 0; h < 2; ++h) {
    s[4 * h + 0] = _mm256_shuffle_ps(t[4 * h], t[4 * h + 2], 0x44);
    s[4 * h + 1] = _mm256_shuffle_ps(t[4 * h], t[4 * h + 2], 0xee);
    s[4 * h + 2] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], 0x44);
    s[4 * h + 3] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], 0xee);
  }
  for (int c = 0; c < 4; ++c) {
    r[c] = _mm256_permute2f128_ps(s[c], s[4 + c], 0x20);
    r[4 + c] = _mm256_permute2f128_ps(s[c], s[4 + c], 0x31);
  }
}

// The pieces packed_gemm::run needs (gemm_packed.hpp lists them).
struct Kernel {
  static constexpr int kMr = 16;  // rows of the register tile (two ymm vectors)
  static constexpr int kNr = 6;   // columns of the register tile

  // Packed panel width for a panel of count rows of A (at most kMr) or columns of B (at most kNr).
  CIDER_AVX2_TARGET static int a_width(Index rows) { return rows > 8 ? 16 : 8; }
  CIDER_AVX2_TARGET static int b_width(Index cols) { return cols > 4 ? 6 : cols > 2 ? 4 : 2; }

  static constexpr int kLanes = 8;  // floats per vector

  // dst[0, count) = src[0, available) followed by zeros; count <= kLanes.
  CIDER_AVX2_TARGET static void copy_lanes(const float* src, Index available, Index count, float* dst) {
    store_first(dst, count, load_first(src, available));
  }

  // Loads min(vectors, 8) vectors of np <= 8 floats (vector i at src + i ld; zeros beyond),
  // transposes them, and stores entry p of each (count <= 8 lanes) at dst + p stride.
  CIDER_AVX2_TARGET static void transpose_block(const float* src, Index ld, Index vectors, Index np, float* dst, Index stride,
                                                Index count) {
    __m256 r[8];
    for (int i = 0; i < 8; ++i) r[i] = i < vectors ? load_first(src + i * ld, np) : _mm256_setzero_ps();
    transpose8(r);
    for (Index p = 0; p < np; ++p) store_first(dst + p * stride, count, r[p]);
  }

  // C tile (rows x cols, at most 8 MV x NR) (+)= A panel (8 MV x kc) * B panel (kc x NR).
  template <int MV, int NR>
  CIDER_AVX2_TARGET static void micro_kernel(Index kc, const float* a, const float* b, float* c, Index ldc, Index rows,
                                             Index cols, bool add) {
    __m256 acc[NR][MV];
#pragma GCC unroll 6
    for (int j = 0; j < NR; ++j)
#pragma GCC unroll 2
      for (int v = 0; v < MV; ++v) acc[j][v] = _mm256_setzero_ps();
    for (Index p = 0; p < kc; ++p, a += 8 * MV, b += NR) {
      __m256 av[MV];
#pragma GCC unroll 2
      for (int v = 0; v < MV; ++v) av[v] = _mm256_loadu_ps(a + 8 * v);
#pragma GCC unroll 6
      for (int j = 0; j < NR; ++j) {
        const __m256 bj = _mm256_broadcast_ss(b + j);
#pragma GCC unroll 2
        for (int v = 0; v < MV; ++v) acc[j][v] = _mm256_fmadd_ps(av[v], bj, acc[j][v]);
      }
    }
#pragma GCC unroll 6
    for (int j = 0; j < NR; ++j) {
      if (j >= cols) break;
      float* cj = c + j * ldc;
#pragma GCC unroll 2
      for (int v = 0; v < MV; ++v) {
        const Index in_tile = rows - 8 * v;
        const __m256 sum = add ? _mm256_add_ps(acc[j][v], load_first(cj + 8 * v, in_tile)) : acc[j][v];
        store_first(cj + 8 * v, in_tile, sum);
      }
    }
  }
};

// C (m x n, ldc) (+)= op(A) op(B); A is m x k (or k x m if trans_a) with leading dimension lda,
// B is k x n (or n x k if trans_b) with leading dimension ldb.
CIDER_AVX2_TARGET inline void gemm(Index m, Index n, Index k, const float* a, Index lda, bool trans_a, const float* b,
                                   Index ldb, bool trans_b, float* c, Index ldc, bool add, Workspace& ws) {
  packed_gemm::run<Kernel>(m, n, k, a, lda, trans_a, b, ldb, trans_b, c, ldc, add, ws);
}

}  // namespace gemm_avx2
}  // namespace cider

#undef CIDER_AVX2_TARGET
#else
#define CIDER_GEMM_AVX2 0
#endif

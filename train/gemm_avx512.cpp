// fp32 GEMM, AVX-512: C[m×n] (+)= op(A)·B with B row-major (contiguous columns), no packing.
// Tile: 8 rows × 32 columns = 16 zmm accumulators + 2 B vectors + 1 broadcast, no spills.
// A is read in place through strides (an 8-row block is 8 sequential streams when A is
// row-major, one contiguous 8-float run when it is stored transposed), B two vectors per k.
// Column tails use masked loads/stores, row tails a shorter tile. Every C element is summed in
// ascending k by one thread. Checked against gemm_portable<double> in tests/train/test_gemm.cpp.
#include <immintrin.h>

#include <algorithm>

#include "train/gemm_kernels.h"

namespace m2d {
namespace train {
namespace {

constexpr int kTileRows = 8;
constexpr int kTileCols = 32;

template <int MR>
void tile(int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b, ptrdiff_t ldb, float* c,
          ptrdiff_t ldc, __mmask16 m0, __mmask16 m1, bool accumulate) {
  __m512 c0[MR], c1[MR];
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) c0[r] = c1[r] = _mm512_setzero_ps();
  for (int p = 0; p < k; ++p) {
    const __m512 b0 = _mm512_maskz_loadu_ps(m0, b + p * ldb);
    const __m512 b1 = _mm512_maskz_loadu_ps(m1, b + p * ldb + 16);
    const float* ap = a + p * csa;
#pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const __m512 av = _mm512_set1_ps(ap[r * rsa]);
      c0[r] = _mm512_fmadd_ps(av, b0, c0[r]);
      c1[r] = _mm512_fmadd_ps(av, b1, c1[r]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < MR; ++r) {
    float* cr = c + r * ldc;
    if (accumulate) {
      c0[r] = _mm512_add_ps(c0[r], _mm512_maskz_loadu_ps(m0, cr));
      c1[r] = _mm512_add_ps(c1[r], _mm512_maskz_loadu_ps(m1, cr + 16));
    }
    _mm512_mask_storeu_ps(cr, m0, c0[r]);
    _mm512_mask_storeu_ps(cr + 16, m1, c1[r]);
  }
}

using TileFn = void (*)(int, const float*, ptrdiff_t, ptrdiff_t, const float*, ptrdiff_t, float*, ptrdiff_t,
                        __mmask16, __mmask16, bool);
constexpr TileFn kTiles[kTileRows + 1] = {nullptr,  tile<1>, tile<2>, tile<3>, tile<4>,
                                          tile<5>, tile<6>, tile<7>, tile<8>};

}  // namespace

void gemm_f32_rowb_avx512(int m, int n, int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b,
                          ptrdiff_t ldb, float* c, ptrdiff_t ldc, bool accumulate, int threads) {
  const int row_tiles = (m + kTileRows - 1) / kTileRows;
  const int col_tiles = (n + kTileCols - 1) / kTileCols;
  const int tiles = row_tiles * col_tiles;
  // Walk along the operand that is larger, so its block stays in L2 while the small one cycles.
  const bool col_major_walk = static_cast<double>(k) * n > static_cast<double>(k) * m;
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && tiles > 1)
  for (int t = 0; t < tiles; ++t) {
    const int it = col_major_walk ? t % row_tiles : t / col_tiles;
    const int jt = col_major_walk ? t / row_tiles : t % col_tiles;
    const int i0 = it * kTileRows, j0 = jt * kTileCols;
    const int rows = std::min(kTileRows, m - i0);
    const int cols = std::min(kTileCols, n - j0);
    const __mmask16 m0 = cols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << cols) - 1u);
    const __mmask16 m1 = cols >= 32 ? __mmask16(0xFFFF) : cols <= 16 ? __mmask16(0) : __mmask16((1u << (cols - 16)) - 1u);
    kTiles[rows](k, a + i0 * rsa, rsa, csa, b + j0, ldb, c + static_cast<ptrdiff_t>(i0) * ldc + j0, ldc, m0, m1,
                 accumulate);
  }
}

}  // namespace train
}  // namespace m2d

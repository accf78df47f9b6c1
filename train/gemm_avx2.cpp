// fp32 GEMM, AVX2+FMA: C[m×n] (+)= op(A)·B with B row-major (contiguous columns), no packing.
// Tile: 6 rows × 16 columns = 12 ymm accumulators + 2 B vectors + 1 broadcast = 15 of 16 ymm.
// Column tails use vmaskmov loads/stores, row tails a shorter tile. Every C element is summed in
// ascending k by one thread. Checked against gemm_portable<double> in tests/train/test_gemm.cpp.
#include <immintrin.h>

#include <algorithm>

#include "train/gemm_kernels.h"

namespace m2d {
namespace train {
namespace {

constexpr int kTileRows = 6;
constexpr int kTileCols = 16;

inline __m256i lane_mask(int cols) {  // lanes [0, cols) set, cols in [0, 8]
  const __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(cols), idx);
}

// Full: every column of the tile is inside C, so plain loads/stores (vmaskmov is slow on some
// cores, the store form especially).
template <int MR, bool Full>
void tile(int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b, ptrdiff_t ldb, float* c,
          ptrdiff_t ldc, __m256i m0, __m256i m1, bool accumulate) {
  __m256 c0[MR], c1[MR];
#pragma GCC unroll 6
  for (int r = 0; r < MR; ++r) c0[r] = c1[r] = _mm256_setzero_ps();
  for (int p = 0; p < k; ++p) {
    const __m256 b0 = Full ? _mm256_loadu_ps(b + p * ldb) : _mm256_maskload_ps(b + p * ldb, m0);
    const __m256 b1 = Full ? _mm256_loadu_ps(b + p * ldb + 8) : _mm256_maskload_ps(b + p * ldb + 8, m1);
    const float* ap = a + p * csa;
#pragma GCC unroll 6
    for (int r = 0; r < MR; ++r) {
      const __m256 av = _mm256_broadcast_ss(ap + r * rsa);
      c0[r] = _mm256_fmadd_ps(av, b0, c0[r]);
      c1[r] = _mm256_fmadd_ps(av, b1, c1[r]);
    }
  }
#pragma GCC unroll 6
  for (int r = 0; r < MR; ++r) {
    float* cr = c + r * ldc;
    if (Full) {
      if (accumulate) {
        c0[r] = _mm256_add_ps(c0[r], _mm256_loadu_ps(cr));
        c1[r] = _mm256_add_ps(c1[r], _mm256_loadu_ps(cr + 8));
      }
      _mm256_storeu_ps(cr, c0[r]);
      _mm256_storeu_ps(cr + 8, c1[r]);
      continue;
    }
    if (accumulate) {
      c0[r] = _mm256_add_ps(c0[r], _mm256_maskload_ps(cr, m0));
      c1[r] = _mm256_add_ps(c1[r], _mm256_maskload_ps(cr + 8, m1));
    }
    _mm256_maskstore_ps(cr, m0, c0[r]);
    _mm256_maskstore_ps(cr + 8, m1, c1[r]);
  }
}

using TileFn = void (*)(int, const float*, ptrdiff_t, ptrdiff_t, const float*, ptrdiff_t, float*, ptrdiff_t, __m256i,
                        __m256i, bool);
constexpr TileFn kTiles[2][kTileRows + 1] = {
    {nullptr, tile<1, false>, tile<2, false>, tile<3, false>, tile<4, false>, tile<5, false>, tile<6, false>},
    {nullptr, tile<1, true>, tile<2, true>, tile<3, true>, tile<4, true>, tile<5, true>, tile<6, true>}};

}  // namespace

void gemm_f32_rowb_avx2(int m, int n, int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b,
                        ptrdiff_t ldb, float* c, ptrdiff_t ldc, bool accumulate, int threads) {
  const int row_tiles = (m + kTileRows - 1) / kTileRows;
  const int col_tiles = (n + kTileCols - 1) / kTileCols;
  const int tiles = row_tiles * col_tiles;
  const bool col_major_walk = n > m;
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && tiles > 1)
  for (int t = 0; t < tiles; ++t) {
    const int it = col_major_walk ? t % row_tiles : t / col_tiles;
    const int jt = col_major_walk ? t / row_tiles : t % col_tiles;
    const int i0 = it * kTileRows, j0 = jt * kTileCols;
    const int rows = std::min(kTileRows, m - i0);
    const int cols = std::min(kTileCols, n - j0);
    const __m256i m0 = lane_mask(std::min(cols, 8)), m1 = lane_mask(std::max(cols - 8, 0));
    kTiles[cols == kTileCols][rows](k, a + i0 * rsa, rsa, csa, b + j0, ldb, c + static_cast<ptrdiff_t>(i0) * ldc + j0, ldc, m0, m1,
                 accumulate);
  }
}

}  // namespace train
}  // namespace m2d

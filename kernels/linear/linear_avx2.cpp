// Linear over packed column panels, AVX2 + FMA. Same layout as the AVX-512 engine; a 32-feature
// panel is 4 ymm, so a pass takes R <= 2 batch rows (8 accumulators + 4 panel vectors).
// Checked against linear_f32_ref (tests/kernels/test_linear.cpp).
#include <immintrin.h>

#include <cmath>

#include "kernels/linear/linear_pack.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

template <int R>
void tile(const LinearShape& s, const LinearArgs& a, int64_t p, int r0) {
  const float* w = a.weights + p * s.in * kLinearNr;
  const float* x = a.src + int64_t(r0) * s.in;
  __m256 acc[R][4];
  for (int r = 0; r < R; ++r)
    for (int q = 0; q < 4; ++q) acc[r][q] = _mm256_setzero_ps();
  for (int k = 0; k < s.in; ++k) {
    const float* wk = w + int64_t(k) * kLinearNr;
    const __m256 w0 = _mm256_loadu_ps(wk), w1 = _mm256_loadu_ps(wk + 8), w2 = _mm256_loadu_ps(wk + 16),
                 w3 = _mm256_loadu_ps(wk + 24);
    for (int r = 0; r < R; ++r) {
      const __m256 xr = _mm256_broadcast_ss(x + int64_t(r) * s.in + k);
      acc[r][0] = _mm256_fmadd_ps(xr, w0, acc[r][0]);
      acc[r][1] = _mm256_fmadd_ps(xr, w1, acc[r][1]);
      acc[r][2] = _mm256_fmadd_ps(xr, w2, acc[r][2]);
      acc[r][3] = _mm256_fmadd_ps(xr, w3, acc[r][3]);
    }
  }
  const int64_t o0 = p * kLinearNr;
  for (int r = 0; r < R; ++r) {
    alignas(32) float v[kLinearNr];
    for (int q = 0; q < 4; ++q) _mm256_store_ps(v + 8 * q, acc[r][q]);
    for (int j = 0; j < kLinearNr && o0 + j < s.out; ++j) {
      const int64_t o = o0 + j, at = int64_t(r0 + r) * s.out + o;
      float y = v[j] + (a.bias ? a.bias[o] : 0.f);
      if (a.residual) y += a.residual[at];
      if (a.act == Activation::relu) y = y > 0.f ? y : 0.f;
      else if (a.act == Activation::sigmoid) y = 1.f / (1.f + std::exp(-y));
      a.dst[at] = y;
    }
  }
}

}  // namespace

void linear_f32_panels_avx2(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t) {
  ClaimIterator panels(t, (s.out + kLinearNr - 1) / kLinearNr, kLinearLeave);
  for (int64_t p = 0; panels.next(&p);)
    for (int r0 = 0; r0 < s.n; r0 += 2) {
      if (s.n - r0 >= 2) tile<2>(s, a, p, r0);
      else tile<1>(s, a, p, r0);
    }
}

}  // namespace m2d

// 16 zmm vdpbf16ps chains, 16 lanes x 2 multiply-adds x 2 flops: 1024 flops per iteration,
// registers only (as fma_peak_avx512.cpp, whose loop this mirrors).
#include <immintrin.h>

#include "kernels/peak/fma_peak.h"

namespace m2d {

double bf16_peak_avx512bf16(int64_t iters, float* sink) {
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(float(i) * 1e-3f);
  const __m512bh m = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(-1e-3f));
  const __m512bh a = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-4f), _mm512_set1_ps(1e-4f));
  for (int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], m, a);
  }
  __m512 s = acc[0];
  for (int i = 1; i < 16; ++i) s = _mm512_add_ps(s, acc[i]);
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, s);
  float total = 0.f;
  for (float v : lanes) total += v;
  *sink = total;
  return double(iters) * 16 * 16 * 2 * 2;
}

}  // namespace m2d

// 16 zmm FMA chains, 16 lanes, 2 flops each: 512 flops per iteration, registers only.
#include <immintrin.h>

#include "kernels/peak/fma_peak.h"

namespace m2d {

double fma_peak_avx512(int64_t iters, float* sink) {
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(float(i) * 1e-3f);
  const __m512 m = _mm512_set1_ps(0.999999f), a = _mm512_set1_ps(1e-7f);
  for (int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_fmadd_ps(acc[i], m, a);
  }
  __m512 s = acc[0];
  for (int i = 1; i < 16; ++i) s = _mm512_add_ps(s, acc[i]);
  // Summed through memory, not _mm512_reduce_add_ps: gcc 12's header makes that one warn
  // (-Wuninitialized on the _mm256_undefined_pd it passes).
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, s);
  float total = 0.f;
  for (float v : lanes) total += v;
  *sink = total;
  return double(iters) * 16 * 16 * 2;
}

}  // namespace m2d

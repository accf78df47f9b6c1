// 16 zmm vpdpbusd chains, 16 lanes x 4 multiply-adds x 2 ops: 2048 int8 ops per iteration,
// registers only (as fma_peak_avx512.cpp, whose loop this mirrors).
#include <immintrin.h>

#include "kernels/peak/fma_peak.h"

namespace m2d {

double int8_peak_avx512vnni(int64_t iters, float* sink) {
  __m512i acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_epi32(i);
  const __m512i u = _mm512_set1_epi8(3), s = _mm512_set1_epi8(-2);
  for (int64_t it = 0; it < iters; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_dpbusd_epi32(acc[i], u, s);
  }
  __m512i sum = acc[0];
  for (int i = 1; i < 16; ++i) sum = _mm512_add_epi32(sum, acc[i]);
  alignas(64) int32_t lanes[16];
  _mm512_store_si512(lanes, sum);
  int64_t total = 0;
  for (int32_t v : lanes) total += v;
  *sink = float(total);
  return double(iters) * 16 * 16 * 4 * 2;
}

}  // namespace m2d

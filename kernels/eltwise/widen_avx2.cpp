// Widening, AVX2 + F16C: 8 values per step; with a scale, the two halves go through double
// (cvtps_pd, mul_pd, cvtpd_ps: the reference's arithmetic, so the result is bit-identical).
#include <immintrin.h>

#include "kernels/eltwise/widen.h"

namespace m2d {

namespace {

inline __m256 load8(const uint16_t* p, HalfType type) {
  const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  if (type == HalfType::f16) return _mm256_cvtph_ps(h);
  const __m256i u = _mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16);
  // Quiet a signalling NaN like the reference (never seen in weights; kept for bit-equality).
  const __m256i abs = _mm256_and_si256(u, _mm256_set1_epi32(0x7fffffff));
  const __m256i nan = _mm256_cmpgt_epi32(abs, _mm256_set1_epi32(0x7f800000));
  return _mm256_castsi256_ps(_mm256_or_si256(u, _mm256_and_si256(nan, _mm256_set1_epi32(0x00400000))));
}

}  // namespace

void widen_panels_avx2(const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0, int64_t b1) {
  const int64_t panel = s.rows * s.width;
  for (int64_t b = b0; b < b1; ++b) {
    const uint16_t* in = src + b * panel;
    float* out = dst + b * panel;
    if (!scale) {
      for (int64_t i = 0; i < panel; i += 8) _mm256_storeu_ps(out + i, load8(in + i, s.type));
      continue;
    }
    const double* sc = scale + b * s.width;
    for (int64_t r = 0; r < s.rows; ++r)
      for (int j = 0; j < s.width; j += 8) {
        const int64_t i = r * s.width + j;
        const __m256 v = load8(in + i, s.type);
        const __m256d lo = _mm256_mul_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(v)), _mm256_loadu_pd(sc + j));
        const __m256d hi = _mm256_mul_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(v, 1)), _mm256_loadu_pd(sc + j + 4));
        _mm256_storeu_ps(out + i, _mm256_set_m128(_mm256_cvtpd_ps(hi), _mm256_cvtpd_ps(lo)));
      }
  }
}

}  // namespace m2d

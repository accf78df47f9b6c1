// Row-wise softmax, AVX2 (softmax.h): the AVX-512 engine's three passes on 8 lanes.
// Checked against softmax_f32_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include <limits>

#include "kernels/softmax/softmax.h"
#include "kernels/softmax/vexp_avx2.h"

namespace m2d {
namespace {

inline __m256i first_lanes(int64_t n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(int(n < 8 ? n : 8)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

}  // namespace

void softmax_f32_avx2(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t) {
  const IndexRange r = split_range(rows, t);
  const __m256 ninf = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t row = r.begin; row < r.end; ++row) {
    const float* x = src + row * cols;
    float* y = dst + row * cols;
    __m256 peak = ninf;
    for (int64_t c = 0; c < cols; c += 8) {
      const __m256i m = first_lanes(cols - c);
      peak = _mm256_max_ps(peak, _mm256_blendv_ps(ninf, _mm256_maskload_ps(x + c, m), _mm256_castsi256_ps(m)));
    }
    __m128 p4 = _mm_max_ps(_mm256_castps256_ps128(peak), _mm256_extractf128_ps(peak, 1));
    p4 = _mm_max_ps(p4, _mm_movehl_ps(p4, p4));
    p4 = _mm_max_ss(p4, _mm_shuffle_ps(p4, p4, 1));
    const __m256 pv = _mm256_set1_ps(_mm_cvtss_f32(p4));
    __m256d lo = _mm256_setzero_pd(), hi = _mm256_setzero_pd();
    for (int64_t c = 0; c < cols; c += 8) {
      const __m256i m = first_lanes(cols - c);
      const __m256 e = _mm256_and_ps(vmath256::exp(_mm256_sub_ps(_mm256_maskload_ps(x + c, m), pv)), _mm256_castsi256_ps(m));
      _mm256_maskstore_ps(y + c, m, e);
      lo = _mm256_add_pd(lo, _mm256_cvtps_pd(_mm256_castps256_ps128(e)));
      hi = _mm256_add_pd(hi, _mm256_cvtps_pd(_mm256_extractf128_ps(e, 1)));
    }
    const __m256d s = _mm256_add_pd(lo, hi);
    __m128d s2 = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd(s, 1));
    s2 = _mm_add_sd(s2, _mm_unpackhi_pd(s2, s2));
    const __m256 inv = _mm256_set1_ps(float(1.0 / _mm_cvtsd_f64(s2)));
    for (int64_t c = 0; c < cols; c += 8) {
      const __m256i m = first_lanes(cols - c);
      _mm256_maskstore_ps(y + c, m, _mm256_mul_ps(_mm256_maskload_ps(y + c, m), inv));
    }
  }
}

}  // namespace m2d

// Mean over the innermost axis, AVX2 (mean_fast.h): 8 rows per step, gathered left to right.
// Checked against mean_f32_lastaxis_ref bit for bit (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include "kernels/mean/mean_fast.h"

namespace m2d {

void mean_f32_lastaxis_avx2(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t) {
  const IndexRange r = split_range(s.rows, t);
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i index = _mm256_mullo_epi32(lanes, _mm256_set1_epi32(int(s.len)));
  const __m256 len = _mm256_set1_ps(float(s.len));
  for (int64_t row = r.begin; row < r.end; row += 8) {
    const int64_t left = r.end - row;
    const __m256i m = _mm256_cmpgt_epi32(_mm256_set1_epi32(int(left < 8 ? left : 8)), lanes);
    const float* x = a.src + row * s.len;
    __m256 acc = _mm256_setzero_ps();
    for (int64_t i = 0; i < s.len; ++i)
      acc = _mm256_add_ps(acc, _mm256_mask_i32gather_ps(_mm256_setzero_ps(), x + i, index, _mm256_castsi256_ps(m), 4));
    _mm256_maskstore_ps(a.dst + row, m, _mm256_div_ps(acc, len));
  }
}

}  // namespace m2d

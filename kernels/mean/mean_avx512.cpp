// Mean over the innermost axis, AVX-512 (mean_fast.h): 16 rows per step, element i of each row
// gathered with index row * len + i, summed left to right; the row tail is a masked gather.
// Checked against mean_f32_lastaxis_ref bit for bit (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include "kernels/mean/mean_fast.h"

namespace m2d {

void mean_f32_lastaxis_avx512(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t) {
  const IndexRange r = split_range(s.rows, t);
  const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i index = _mm512_mullo_epi32(lanes, _mm512_set1_epi32(int(s.len)));
  const __m512 len = _mm512_set1_ps(float(s.len));
  for (int64_t row = r.begin; row < r.end; row += 16) {
    const int64_t left = r.end - row;
    const __mmask16 m = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const float* x = a.src + row * s.len;
    __m512 acc = _mm512_setzero_ps();
    for (int64_t i = 0; i < s.len; ++i)
      acc = _mm512_add_ps(acc, _mm512_mask_i32gather_ps(_mm512_setzero_ps(), m, index, x + i, 4));
    _mm512_mask_storeu_ps(a.dst + row, m, _mm512_div_ps(acc, len));
  }
}

}  // namespace m2d

// maxpool2d 3x3 / 2 / pad 1, AVX-512 (maxpool2d_fast.h): 16 outputs per step. For outputs
// ox0..ox0+15, v0 = the column max of the input rows at x = 2*ox0-1 .. 2*ox0+30 (two zmm) and
// v1 = the same at x = 2*ox0+1 ..; output j = max(v0[2j], v0[2j+1], v1[2j]).
// Checked against maxpool2d_f32_nchw_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include <limits>

#include "kernels/maxpool2d/maxpool2d_fast.h"

namespace m2d {
namespace {

inline __mmask16 in_image(int x0, int w) {  // lanes l with 0 <= x0 + l < w
  const __m512i x = _mm512_add_epi32(_mm512_set1_epi32(x0),
                                     _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15));
  return _mm512_cmpge_epi32_mask(x, _mm512_setzero_si512()) & _mm512_cmplt_epi32_mask(x, _mm512_set1_epi32(w));
}

// vmaxps without the passthrough operand GCC 12 warns about (_mm512_undefined_ps).
inline __m512 vmax(__m512 a, __m512 b) { return _mm512_maskz_max_ps(__mmask16(0xffff), a, b); }

}  // namespace

void maxpool2d_f32_3x3s2_avx512(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t) {
  const int oh = s.out_h(), ow = s.out_w();
  const IndexRange planes = split_range(int64_t(s.n) * s.c, t);
  const __m512 ninf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  for (int64_t p = planes.begin; p < planes.end; ++p) {
    const float* src = a.src + p * s.h * s.w;
    float* dst = a.dst + p * oh * ow;
    for (int oy = 0; oy < oh; ++oy) {
      const int y0 = 2 * oy - 1 < 0 ? 0 : 2 * oy - 1, y1 = 2 * oy + 1 < s.h ? 2 * oy + 1 : s.h - 1;
      for (int ox0 = 0; ox0 < ow; ox0 += 16) {
        const int x0 = 2 * ox0 - 1;
        const __mmask16 m0 = in_image(x0, s.w), m1 = in_image(x0 + 16, s.w), m2 = in_image(x0 + 2, s.w),
                        m3 = in_image(x0 + 18, s.w);
        __m512 a0 = ninf, a1 = ninf, b0 = ninf, b1 = ninf;
        for (int y = y0; y <= y1; ++y) {
          const float* row = src + int64_t(y) * s.w + x0;
          a0 = vmax(a0, _mm512_mask_loadu_ps(ninf, m0, row));
          a1 = vmax(a1, _mm512_mask_loadu_ps(ninf, m1, row + 16));
          b0 = vmax(b0, _mm512_mask_loadu_ps(ninf, m2, row + 2));
          b1 = vmax(b1, _mm512_mask_loadu_ps(ninf, m3, row + 18));
        }
        const __m512 left = _mm512_permutex2var_ps(a0, even, a1), mid = _mm512_permutex2var_ps(a0, odd, a1),
                     right = _mm512_permutex2var_ps(b0, even, b1);
        const int left_n = ow - ox0;
        const __mmask16 store = left_n >= 16 ? __mmask16(0xffff) : __mmask16((1u << left_n) - 1u);
        _mm512_mask_storeu_ps(dst + int64_t(oy) * ow + ox0, store, vmax(vmax(left, mid), right));
      }
    }
  }
}

}  // namespace m2d

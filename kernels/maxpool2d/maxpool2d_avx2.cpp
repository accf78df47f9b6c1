// maxpool2d 3x3 / 2 / pad 1, AVX2 (maxpool2d_fast.h): the AVX-512 engine's scheme on 8 outputs
// per step; even / odd lanes split with vshufps + vpermpd.
// Checked against maxpool2d_f32_nchw_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include <limits>

#include "kernels/maxpool2d/maxpool2d_fast.h"

namespace m2d {
namespace {

inline __m256i in_image(int x0, int w) {
  const __m256i x = _mm256_add_epi32(_mm256_set1_epi32(x0), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  return _mm256_and_si256(_mm256_cmpgt_epi32(x, _mm256_set1_epi32(-1)), _mm256_cmpgt_epi32(_mm256_set1_epi32(w), x));
}

inline __m256 load_or(const float* p, __m256i m, __m256 fill) {
  return _mm256_blendv_ps(fill, _mm256_maskload_ps(p, m), _mm256_castsi256_ps(m));
}

inline __m256 evens(__m256 a, __m256 b) {
  return _mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, 0x88)), 0xD8));
}
inline __m256 odds(__m256 a, __m256 b) {
  return _mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(a, b, 0xDD)), 0xD8));
}

}  // namespace

void maxpool2d_f32_3x3s2_avx2(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t) {
  const int oh = s.out_h(), ow = s.out_w();
  const IndexRange planes = split_range(int64_t(s.n) * s.c, t);
  const __m256 ninf = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t p = planes.begin; p < planes.end; ++p) {
    const float* src = a.src + p * s.h * s.w;
    float* dst = a.dst + p * oh * ow;
    for (int oy = 0; oy < oh; ++oy) {
      const int y0 = 2 * oy - 1 < 0 ? 0 : 2 * oy - 1, y1 = 2 * oy + 1 < s.h ? 2 * oy + 1 : s.h - 1;
      for (int ox0 = 0; ox0 < ow; ox0 += 8) {
        const int x0 = 2 * ox0 - 1;
        const __m256i m0 = in_image(x0, s.w), m1 = in_image(x0 + 8, s.w), m2 = in_image(x0 + 2, s.w),
                      m3 = in_image(x0 + 10, s.w);
        __m256 a0 = ninf, a1 = ninf, b0 = ninf, b1 = ninf;
        for (int y = y0; y <= y1; ++y) {
          const float* row = src + int64_t(y) * s.w + x0;
          a0 = _mm256_max_ps(a0, load_or(row, m0, ninf));
          a1 = _mm256_max_ps(a1, load_or(row + 8, m1, ninf));
          b0 = _mm256_max_ps(b0, load_or(row + 2, m2, ninf));
          b1 = _mm256_max_ps(b1, load_or(row + 10, m3, ninf));
        }
        const __m256 v = _mm256_max_ps(_mm256_max_ps(evens(a0, a1), odds(a0, a1)), evens(b0, b1));
        const __m256i store = _mm256_cmpgt_epi32(_mm256_set1_epi32(ow - ox0), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
        _mm256_maskstore_ps(dst + int64_t(oy) * ow + ox0, store, v);
      }
    }
  }
}

}  // namespace m2d

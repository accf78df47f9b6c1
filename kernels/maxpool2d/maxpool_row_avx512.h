// One output row of the 3x3 / stride 2 / pad 1 max-pool, AVX-512: shared by the max-pool kernel
// (maxpool2d_avx512.cpp) and the stem fused with it (kernels/conv2d_mono), so that both take the
// same maxima in the same order and agree bit for bit, NaNs and signed zeros included. The order:
// per input row, output j's horizontal maximum h = max(max(left, mid), right) of the columns
// 2j-1, 2j, 2j+1 (hmax3; columns outside the image are -inf), then the rows' h top to bottom,
// max(max(h0, h1), h2). The fused stem takes h from its tiles' registers and keeps only h rows.
// Include only from files compiled with AVX-512 flags.
#pragma once

#include <immintrin.h>

#include <limits>

namespace m2d {
namespace avx512_pool {

inline __mmask16 in_image(int x0, int w) {  // lanes l with 0 <= x0 + l < w
  const __m512i x = _mm512_add_epi32(_mm512_set1_epi32(x0),
                                     _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15));
  return _mm512_cmpge_epi32_mask(x, _mm512_setzero_si512()) & _mm512_cmplt_epi32_mask(x, _mm512_set1_epi32(w));
}

// vmaxps without the passthrough operand GCC 12 warns about (_mm512_undefined_ps).
inline __m512 vmax(__m512 a, __m512 b) { return _mm512_maskz_max_ps(__mmask16(0xffff), a, b); }

// Output j's horizontal maximum from its three columns (the order both users take).
inline __m512 hmax3(__m512 left, __m512 mid, __m512 right) { return vmax(vmax(left, mid), right); }

// rows: the nrows (1-3) input rows of the window, top to bottom, each w floats; dst: ow outputs.
// 16 outputs per step: a = the row's columns 2*ox0-1 .. 2*ox0+30 (two zmm), b = the same from
// 2*ox0+1; left / mid / right of output j are a[2j], a[2j+1], b[2j].
inline void maxpool_row_3x3s2(const float* const* rows, int nrows, int w, int ow, float* dst) {
  const __m512 ninf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  for (int ox0 = 0; ox0 < ow; ox0 += 16) {
    const int x0 = 2 * ox0 - 1;
    const __mmask16 m0 = in_image(x0, w), m1 = in_image(x0 + 16, w), m2 = in_image(x0 + 2, w), m3 = in_image(x0 + 18, w);
    __m512 out = ninf;
    for (int i = 0; i < nrows; ++i) {
      const float* row = rows[i] + x0;  // masked-off lanes are not read
      const __m512 a0 = _mm512_mask_loadu_ps(ninf, m0, row), a1 = _mm512_mask_loadu_ps(ninf, m1, row + 16);
      const __m512 b0 = _mm512_mask_loadu_ps(ninf, m2, row + 2), b1 = _mm512_mask_loadu_ps(ninf, m3, row + 18);
      const __m512 h = hmax3(_mm512_permutex2var_ps(a0, even, a1), _mm512_permutex2var_ps(a0, odd, a1),
                             _mm512_permutex2var_ps(b0, even, b1));
      out = i == 0 ? h : vmax(out, h);
    }
    const int left_n = ow - ox0;
    const __mmask16 store = left_n >= 16 ? __mmask16(0xffff) : __mmask16((1u << left_n) - 1u);
    _mm512_mask_storeu_ps(dst + ox0, store, out);
  }
}

}  // namespace avx512_pool
}  // namespace m2d

// Row-wise softmax, AVX-512 (softmax.h): a max pass, an exp pass that stores exp(x - max) and
// sums it in double (two zmm of 8 doubles), a scale pass; the row tail is masked.
// Checked against softmax_f32_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include <limits>

#include "kernels/softmax/softmax.h"
#include "kernels/softmax/vexp_avx512.h"

namespace m2d {
namespace {

inline __m512 vmax(__m512 a, __m512 b) { return _mm512_maskz_max_ps(__mmask16(0xffff), a, b); }

inline __mmask16 first_lanes(int64_t n) { return n >= 16 ? __mmask16(0xffff) : __mmask16((1u << n) - 1u); }

}  // namespace

void softmax_f32_avx512(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t) {
  const IndexRange r = split_range(rows, t);
  const __m512 ninf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t row = r.begin; row < r.end; ++row) {
    const float* x = src + row * cols;
    float* y = dst + row * cols;
    __m512 peak = ninf;
    for (int64_t c = 0; c < cols; c += 16) peak = vmax(peak, _mm512_mask_loadu_ps(ninf, first_lanes(cols - c), x + c));
    alignas(64) float lanes[16];
    _mm512_store_ps(lanes, peak);
    float top = lanes[0];
    for (float v : lanes) top = v > top ? v : top;
    const __m512 pv = _mm512_set1_ps(top);
    __m512d lo = _mm512_setzero_pd(), hi = _mm512_setzero_pd();
    for (int64_t c = 0; c < cols; c += 16) {
      const __mmask16 m = first_lanes(cols - c);
      const __m512 e = _mm512_maskz_mov_ps(m, vmath512::exp(_mm512_sub_ps(_mm512_maskz_loadu_ps(m, x + c), pv)));
      _mm512_mask_storeu_ps(y + c, m, e);
      lo = _mm512_add_pd(lo, _mm512_maskz_cvtps_pd(__mmask8(0xff), _mm512_maskz_extractf32x8_ps(__mmask8(0xff), e, 0)));
      hi = _mm512_add_pd(hi, _mm512_maskz_cvtps_pd(__mmask8(0xff), _mm512_maskz_extractf32x8_ps(__mmask8(0xff), e, 1)));
    }
    alignas(64) double parts[8];
    _mm512_store_pd(parts, _mm512_add_pd(lo, hi));
    double total = 0;
    for (double v : parts) total += v;
    const __m512 inv = _mm512_set1_ps(float(1.0 / total));
    for (int64_t c = 0; c < cols; c += 16) {
      const __mmask16 m = first_lanes(cols - c);
      _mm512_mask_storeu_ps(y + c, m, _mm512_mul_ps(_mm512_maskz_loadu_ps(m, y + c), inv));
    }
  }
}

}  // namespace m2d

// The epilogue activation of the AVX-512 convolution engines (conv2d, Winograd, single-channel),
// shared so that they round alike. Include only from files compiled with AVX-512 flags.
#pragma once

#include <immintrin.h>

#include <cmath>
#include <cstdint>

#include "kernels/activation.h"

namespace m2d {
namespace avx512_epilogue {

inline __m512 activate(__m512 v, Activation act) {
  if (act == Activation::relu) return _mm512_max_ps(v, _mm512_setzero_ps());
  if (act == Activation::sigmoid) {
    // Rare (D3's last layer runs elsewhere); exact expf per lane keeps parity with the reference.
    alignas(64) float t[16];
    _mm512_store_ps(t, v);
    for (float& x : t) x = 1.f / (1.f + std::exp(-x));
    return _mm512_load_ps(t);
  }
  return v;
}

// One row of a GEMM tile stored from registers (the engines' direct paths): + bias, + residual
// (may be null), then ReLU where relu; lanes 0-15 to dst[at0..], 16-31 to dst[at1..], the
// residual read at the same indices. The epilogue's adds in its order, so the bits equal those
// of the panel-buffer path.
__attribute__((always_inline)) inline void store_row_direct(__m512 lo, __m512 hi, float bias, const float* residual,
                                                            float* dst, int64_t at0, int64_t at1, bool relu) {
  const __m512 b = _mm512_set1_ps(bias);
  __m512 v0 = _mm512_add_ps(lo, b), v1 = _mm512_add_ps(hi, b);
  if (residual) {
    v0 = _mm512_add_ps(v0, _mm512_loadu_ps(residual + at0));
    v1 = _mm512_add_ps(v1, _mm512_loadu_ps(residual + at1));
  }
  if (relu) v0 = _mm512_max_ps(v0, _mm512_setzero_ps()), v1 = _mm512_max_ps(v1, _mm512_setzero_ps());
  _mm512_storeu_ps(dst + at0, v0);
  _mm512_storeu_ps(dst + at1, v1);
}

}  // namespace avx512_epilogue
}  // namespace m2d

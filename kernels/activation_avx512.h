// The epilogue activation of the AVX-512 convolution engines (conv2d, Winograd, single-channel),
// shared so that they round alike. Include only from files compiled with AVX-512 flags.
#pragma once

#include <immintrin.h>

#include <cmath>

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

}  // namespace avx512_epilogue
}  // namespace m2d

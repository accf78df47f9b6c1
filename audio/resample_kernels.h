// Dot products for the polyphase resampler: dst[t] = sum_j w[phase(t)][j] * x[start(t) + j].
// Internal to audio/; the AVX2 variant lives in resample_avx2.cpp (its own ISA flags).
#pragma once

#include <cstddef>

namespace m2d {
namespace detail {

float dot_f32_ref(const float* a, const float* b, size_t n);
#if M2D_HAS_AVX2
float dot_f32_avx2(const float* a, const float* b, size_t n);
#endif

}  // namespace detail
}  // namespace m2d

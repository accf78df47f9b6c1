// Scalar peak (what the reference kernels could reach at best) and the ISA switch.
#include "kernels/peak/fma_peak.h"

#include <cmath>

namespace m2d {

double fma_peak_scalar(int64_t iters, float* sink) {
  float acc[8];
  for (int i = 0; i < 8; ++i) acc[i] = float(i) * 1e-3f;
  for (int64_t it = 0; it < iters; ++it)
    for (int i = 0; i < 8; ++i) acc[i] = acc[i] * 0.999999f + 1e-7f;
  float s = 0;
  for (float v : acc) s += v;
  *sink = s;
  return double(iters) * 8 * 2;
}

double fma_peak(Isa isa, int64_t iters, float* sink) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return fma_peak_avx512(iters, sink);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return fma_peak_avx2(iters, sink);
#endif
  return fma_peak_scalar(iters, sink);
}

}  // namespace m2d

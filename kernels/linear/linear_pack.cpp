// Linear panels: packing, the scalar engine over the packed layout and the ISA switch.
#include "kernels/linear/linear_pack.h"

#include <cmath>

#include "kernels/work_claims.h"

namespace m2d {

size_t linear_packed_floats(int in, int out) { return size_t((out + kLinearNr - 1) / kLinearNr) * kLinearNr * size_t(in); }

void linear_pack_out_in(int in, int out, const float* w, float* packed) {
  const int panels = (out + kLinearNr - 1) / kLinearNr;
  for (int p = 0; p < panels; ++p)
    for (int k = 0; k < in; ++k)
      for (int j = 0; j < kLinearNr; ++j) {
        const int o = p * kLinearNr + j;
        packed[(int64_t(p) * in + k) * kLinearNr + j] = o < out ? w[int64_t(o) * in + k] : 0.f;
      }
}

void linear_pack_in_out(int in, int out, const float* w, float* packed) {
  const int panels = (out + kLinearNr - 1) / kLinearNr;
  for (int p = 0; p < panels; ++p)
    for (int k = 0; k < in; ++k)
      for (int j = 0; j < kLinearNr; ++j) {
        const int o = p * kLinearNr + j;
        packed[(int64_t(p) * in + k) * kLinearNr + j] = o < out ? w[int64_t(k) * out + o] : 0.f;
      }
}

void linear_f32_panels_scalar(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t) {
  ClaimIterator panels(t, (s.out + kLinearNr - 1) / kLinearNr, kLinearLeave);
  for (int64_t p = 0; panels.next(&p);)
    for (int r = 0; r < s.n; ++r)
      for (int j = 0; j < kLinearNr; ++j) {
        const int64_t o = p * kLinearNr + j;
        if (o >= s.out) break;
        float acc = 0.f;
        const float* w = a.weights + p * s.in * kLinearNr + j;
        for (int k = 0; k < s.in; ++k) acc += a.src[int64_t(r) * s.in + k] * w[int64_t(k) * kLinearNr];
        if (a.bias) acc += a.bias[o];
        if (a.residual) acc += a.residual[int64_t(r) * s.out + o];
        if (a.act == Activation::relu) acc = acc > 0.f ? acc : 0.f;
        else if (a.act == Activation::sigmoid) acc = 1.f / (1.f + std::exp(-acc));
        a.dst[int64_t(r) * s.out + o] = acc;
      }
}

void linear_f32_panels(Isa isa, const LinearShape& s, const LinearArgs& a, const ThreadSplit& t) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return linear_f32_panels_avx512(s, a, t);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return linear_f32_panels_avx2(s, a, t);
#endif
  linear_f32_panels_scalar(s, a, t);
}

}  // namespace m2d

// The bf16 linear's scalar twin (linear_bf16.h): same rounding, same order. No FMA contraction.
#include <cmath>
#include <cstring>

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/linear_bf16/linear_bf16.h"

namespace m2d {
void linear_bf16_panels_scalar(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float*) {
  const int64_t pairs = gemm_bf16_pairs(s.in);
  const IndexRange panels = split_range((s.out + kLinearNr - 1) / kLinearNr, t);
  const auto x_at = [&](int r, int64_t i) { return i < s.in ? bf16_value(bf16_round(a.src[int64_t(r) * s.in + i])) : 0.f; };
  for (int64_t p = panels.begin; p < panels.end; ++p)
    for (int c = 0; c < kLinearNr; ++c) {
      const int64_t o = p * kLinearNr + c;
      if (o >= s.out) break;
      for (int r = 0; r < s.n; ++r) {
        float acc = 0.f;
        for (int64_t j = 0; j < pairs; ++j) {
          const uint16_t* w = a.packed + ((p * pairs + j) * kLinearNr + c) * 2;
          acc = bf16_ftz(acc + bf16_value(w[1]) * x_at(r, 2 * j + 1));
          acc = bf16_ftz(acc + bf16_value(w[0]) * x_at(r, 2 * j));
        }
        if (a.bias) acc += a.bias[o];
        const int64_t at = int64_t(r) * s.out + o;
        if (a.residual) acc += a.residual[at];
        if (a.act == Activation::relu) acc = acc > 0.f ? acc : 0.f;
        else if (a.act == Activation::sigmoid) acc = 1.f / (1.f + std::exp(-acc));
        a.dst[at] = acc;
      }
    }
}

}  // namespace m2d

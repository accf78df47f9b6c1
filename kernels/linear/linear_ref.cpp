// linear reference: dst[n][o] = act(bias[o] + Σ_i src[n][i] * W[o][i] + residual[n][o]),
// the sum left to right in fp32. Checked against a direct formula and PyTorch.
#include "kernels/linear/linear.h"

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void linear_f32_ref(const LinearShape& s, const LinearArgs& a) {
  for (int n = 0; n < s.n; ++n) {
    const float* x = a.src + int64_t(n) * s.in;
    for (int o = 0; o < s.out; ++o) {
      const float* w = a.weights + int64_t(o) * s.in;
      float acc = 0.f;
      for (int i = 0; i < s.in; ++i) acc += x[i] * w[i];
      float v = (a.bias ? a.bias[o] : 0.f) + acc;
      if (a.residual) v += a.residual[int64_t(n) * s.out + o];
      a.dst[int64_t(n) * s.out + o] = activate_ref(v, a.act);
    }
  }
}

}  // namespace m2d

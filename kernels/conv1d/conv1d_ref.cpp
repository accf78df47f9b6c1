// conv1d reference: NCW, weights [c_out][c_in][k]. Each output is bias + Σ over (c_in, k) in
// that order, then the activation. Checked against a direct formula and PyTorch.
#include "kernels/conv1d/conv1d.h"

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void conv1d_f32_ncw_ref(const Conv1dShape& s, const Conv1dArgs& a) {
  const int ow_n = s.out_w();
  for (int n = 0; n < s.n; ++n) {
    for (int co = 0; co < s.c_out; ++co) {
      float* dst = a.dst + (int64_t(n) * s.c_out + co) * ow_n;
      for (int ox = 0; ox < ow_n; ++ox) {
        float acc = 0.f;
        for (int ci = 0; ci < s.c_in; ++ci) {
          const float* src = a.src + (int64_t(n) * s.c_in + ci) * s.w;
          const float* w = a.weights + (int64_t(co) * s.c_in + ci) * s.k;
          for (int kx = 0; kx < s.k; ++kx) {
            const int ix = ox * s.stride - s.pad + kx;
            if (ix >= 0 && ix < s.w) acc += w[kx] * src[ix];
          }
        }
        dst[ox] = activate_ref((a.bias ? a.bias[co] : 0.f) + acc, a.act);
      }
    }
  }
}

}  // namespace m2d

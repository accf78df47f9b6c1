// conv_transpose1d reference: NCW, weights [c_in][c_out][k]; the scatter definition
// (ox = ix*stride - pad + kx), cropped taps skipped. Checked as the adjoint of
// conv1d_f32_ncw_ref and against PyTorch.
#include "kernels/conv_transpose1d/conv_transpose1d.h"

#include <algorithm>

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void conv_transpose1d_f32_ncw_ref(const ConvTranspose1dShape& s, const ConvTranspose1dArgs& a) {
  const int ow_n = s.out_w();
  for (int n = 0; n < s.n; ++n) {
    for (int co = 0; co < s.c_out; ++co) {
      float* dst = a.dst + (int64_t(n) * s.c_out + co) * ow_n;
      std::fill(dst, dst + ow_n, 0.f);
      for (int ci = 0; ci < s.c_in; ++ci) {
        const float* src = a.src + (int64_t(n) * s.c_in + ci) * s.w;
        const float* w = a.weights + (int64_t(ci) * s.c_out + co) * s.k;
        for (int kx = 0; kx < s.k; ++kx) {
          for (int ix = 0; ix < s.w; ++ix) {
            const int ox = ix * s.stride - s.pad + kx;
            if (ox >= 0 && ox < ow_n) dst[ox] += w[kx] * src[ix];
          }
        }
      }
      const float b = a.bias ? a.bias[co] : 0.f;
      for (int i = 0; i < ow_n; ++i) dst[i] = activate_ref(b + dst[i], a.act);
    }
  }
}

}  // namespace m2d

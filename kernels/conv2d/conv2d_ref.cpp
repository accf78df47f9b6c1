// conv2d reference: NCHW, OIHW weights, any kernel/stride/pad. Checked against a direct
// formula and PyTorch (tests/nets). Each output is bias + Σ over (c_in, kh, kw) in that order,
// then + residual, then the activation; -ffp-contract=off keeps every product rounded.
// The innermost loop runs along an output row so that stride 1 vectorises without
// reassociating a sum.
#include "kernels/conv2d/conv2d.h"

#include <algorithm>

#include "kernels/eltwise/eltwise.h"

namespace m2d {

namespace {

// Output columns [lo, hi) whose input column ow*stride - pad + kx lies inside [0, w).
void valid_range(int in, int out, int stride, int pad, int tap, int& lo, int& hi) {
  lo = 0;
  while (lo < out && lo * stride - pad + tap < 0) ++lo;
  hi = out;
  while (hi > lo && (hi - 1) * stride - pad + tap >= in) --hi;
}

}  // namespace

void conv2d_f32_nchw_ref(const Conv2dShape& s, const Conv2dArgs& a) {
  const int oh_n = s.out_h(), ow_n = s.out_w();
  const int64_t in_plane = int64_t(s.h) * s.w, out_plane = int64_t(oh_n) * ow_n;
  for (int n = 0; n < s.n; ++n) {
    for (int co = 0; co < s.c_out; ++co) {
      float* dst = a.dst + (int64_t(n) * s.c_out + co) * out_plane;
      std::fill(dst, dst + out_plane, 0.f);
      for (int ci = 0; ci < s.c_in; ++ci) {
        const float* src = a.src + (int64_t(n) * s.c_in + ci) * in_plane;
        const float* w = a.weights + (int64_t(co) * s.c_in + ci) * s.kh * s.kw;
        for (int ky = 0; ky < s.kh; ++ky) {
          for (int kx = 0; kx < s.kw; ++kx) {
            const float wv = w[ky * s.kw + kx];
            int x_lo, x_hi;
            valid_range(s.w, ow_n, s.stride, s.pad, kx, x_lo, x_hi);
            for (int oy = 0; oy < oh_n; ++oy) {
              const int iy = oy * s.stride - s.pad + ky;
              if (iy < 0 || iy >= s.h) continue;
              const float* row = src + int64_t(iy) * s.w;
              float* out = dst + int64_t(oy) * ow_n;
              for (int ox = x_lo; ox < x_hi; ++ox) out[ox] += wv * row[ox * s.stride - s.pad + kx];
            }
          }
        }
      }
      const float b = a.bias ? a.bias[co] : 0.f;
      const float* res = a.residual ? a.residual + (int64_t(n) * s.c_out + co) * out_plane : nullptr;
      for (int64_t i = 0; i < out_plane; ++i) {
        float v = b + dst[i];
        if (res) v += res[i];
        dst[i] = activate_ref(v, a.act);
      }
    }
  }
}

}  // namespace m2d

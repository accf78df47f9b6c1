// conv_transpose2d reference: NCHW, weights [c_in][c_out][k][k] (PyTorch's layout). Checked as
// the adjoint of conv2d_f32_nchw_ref (<conv(x), y> = <x, convT(y)>) and against PyTorch.
// Written as a scatter of every input pixel through every tap: dst[oy][ox] with
// oy = iy*stride - pad + ky, the definition, with cropped taps skipped.
#include "kernels/conv_transpose2d/conv_transpose2d.h"

#include <algorithm>

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void conv_transpose2d_f32_nchw_ref(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a) {
  const int oh_n = s.out_h(), ow_n = s.out_w();
  const int64_t in_plane = int64_t(s.h) * s.w, out_plane = int64_t(oh_n) * ow_n;
  for (int n = 0; n < s.n; ++n) {
    for (int co = 0; co < s.c_out; ++co) {
      float* dst = a.dst + (int64_t(n) * s.c_out + co) * out_plane;
      std::fill(dst, dst + out_plane, 0.f);
      for (int ci = 0; ci < s.c_in; ++ci) {
        const float* src = a.src + (int64_t(n) * s.c_in + ci) * in_plane;
        const float* w = a.weights + (int64_t(ci) * s.c_out + co) * s.k * s.k;
        for (int ky = 0; ky < s.k; ++ky) {
          for (int kx = 0; kx < s.k; ++kx) {
            const float wv = w[ky * s.k + kx];
            for (int iy = 0; iy < s.h; ++iy) {
              const int oy = iy * s.stride - s.pad + ky;
              if (oy < 0 || oy >= oh_n) continue;
              const float* row = src + int64_t(iy) * s.w;
              float* out = dst + int64_t(oy) * ow_n;
              for (int ix = 0; ix < s.w; ++ix) {
                const int ox = ix * s.stride - s.pad + kx;
                if (ox >= 0 && ox < ow_n) out[ox] += wv * row[ix];
              }
            }
          }
        }
      }
      const float b = a.bias ? a.bias[co] : 0.f;
      for (int64_t i = 0; i < out_plane; ++i) dst[i] = activate_ref(b + dst[i], a.act);
    }
  }
}

}  // namespace m2d

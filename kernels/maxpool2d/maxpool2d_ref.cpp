// maxpool2d reference: NCHW; out-of-range taps are skipped, which equals -inf padding.
#include "kernels/maxpool2d/maxpool2d.h"

#include <limits>

namespace m2d {

void maxpool2d_f32_nchw_ref(const Maxpool2dShape& s, const Maxpool2dArgs& a) {
  const int oh_n = s.out_h(), ow_n = s.out_w();
  for (int64_t plane = 0; plane < int64_t(s.n) * s.c; ++plane) {
    const float* src = a.src + plane * s.h * s.w;
    float* dst = a.dst + plane * oh_n * ow_n;
    for (int oy = 0; oy < oh_n; ++oy) {
      for (int ox = 0; ox < ow_n; ++ox) {
        float best = -std::numeric_limits<float>::infinity();
        for (int ky = 0; ky < s.k; ++ky) {
          const int iy = oy * s.stride - s.pad + ky;
          if (iy < 0 || iy >= s.h) continue;
          for (int kx = 0; kx < s.k; ++kx) {
            const int ix = ox * s.stride - s.pad + kx;
            if (ix < 0 || ix >= s.w) continue;
            const float v = src[iy * s.w + ix];
            best = v > best ? v : best;
          }
        }
        dst[oy * ow_n + ox] = best;
      }
    }
  }
}

}  // namespace m2d

// The bf16 GEMM engine's scalar twin: im2col, rounding and summation order as the AVX-512 BF16
// engine (gemm_bf16.h), in plain loops. Compiled without FMA contraction.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/gemm_bf16/gemm_bf16.h"

namespace m2d {
void gemm_conv_bf16_scalar(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float*) {
  const GemmShare share = gemm_share(g, t);
  const int64_t k_total = g.k(), pairs = gemm_bf16_pairs(k_total), total = g.cols();
  const int64_t plane = int64_t(g.out_h) * g.out_w;
  const int taps = g.kh * g.kw;
  // Column col's im2col value at row kk, rounded to bf16 (zero in the padding and past K).
  const auto b_at = [&](int img, int oy, int ox, int64_t kk) -> float {
    if (kk >= k_total) return 0.f;
    const int ic = int(kk / taps), tap = int(kk % taps);
    const int y = oy * g.stride + tap / g.kw - g.pad_y, x = ox * g.stride + tap % g.kw - g.pad_x;
    if (y < 0 || y >= g.h || x < 0 || x >= g.w) return 0.f;
    return bf16_value(bf16_round(a.src[((int64_t(img) * g.c_in + ic) * g.h + y) * g.w + x]));
  };
  for (int64_t col = share.panels.begin * kGemmNr; col < std::min(total, share.panels.end * kGemmNr); ++col) {
    const int img = int(col / plane);
    const int oy = int(col % plane / g.out_w), ox = int(col % plane % g.out_w);
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = int(b) * kGemmMr + r;
        if (oc >= g.c_out) break;
        float acc = 0.f;
        for (int64_t p = 0; p < pairs; ++p) {
          const uint16_t* w = a.packed + ((b * pairs + p) * kGemmMr + r) * 2;
          // vdpbf16ps: the odd element of the pair first, then the even one, each add rounded.
          acc = bf16_ftz(acc + bf16_value(w[1]) * b_at(img, oy, ox, 2 * p + 1));
          acc = bf16_ftz(acc + bf16_value(w[0]) * b_at(img, oy, ox, 2 * p));
        }
        const int64_t at = img * g.dst_img + oc * g.dst_ch + int64_t(oy * g.y_step + g.y_off) * g.dst_row +
                           ox * g.x_step + g.x_off;
        if (a.bias) acc += a.bias[oc];
        if (a.residual) acc += a.residual[at];
        if (a.act == Activation::relu) acc = acc > 0.f ? acc : 0.f;
        else if (a.act == Activation::sigmoid) acc = 1.f / (1.f + std::exp(-acc));
        a.dst[at] = acc;
      }
  }
}

}  // namespace m2d

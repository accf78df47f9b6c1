// The int8 kernels' scalar twins: im2col, quantisation, integer sums and epilogue as the AVX-512
// VNNI kernels (gemm_int8.h), in plain loops. Compiled without FMA contraction: the epilogue's
// multiply and adds round one by one, as the vector code's separate instructions do.
#include <algorithm>
#include <cmath>

#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/linear/linear_pack.h"

namespace m2d {
namespace {

float finish(float v, const float* bias, int64_t oc, const float* residual, int64_t at, Activation act) {
  v = v + (bias ? bias[oc] : 0.f);
  if (residual) v = v + residual[at];
  if (act == Activation::relu) v = v > 0.f ? v : 0.f;
  else if (act == Activation::sigmoid) v = 1.f / (1.f + std::exp(-v));
  return v;
}

}  // namespace

void gemm_conv_int8_scalar(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float*) {
  const GemmShare share = gemm_share(g, t);
  const int64_t k_total = g.k(), quads = gemm_int8_quads(k_total), total = g.cols();
  const int64_t plane = int64_t(g.out_h) * g.out_w;
  // Column col's im2col value at row kk, quantised (the padding is x = 0); 0 past K.
  const auto q_at = [&](int img, int oy, int ox, int64_t kk) -> int32_t {
    return kk < k_total ? int8_quantize_u8(gemm_im2col_at(g, a.src, img, oy, ox, kk), a.src_inv_scale, a.src_zero_point) : 0;
  };
  for (int64_t col = share.panels.begin * kGemmNr; col < std::min(total, share.panels.end * kGemmNr); ++col) {
    const int img = int(col / plane);
    const int oy = int(col % plane / g.out_w), ox = int(col % plane % g.out_w);
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = int(b) * kGemmMr + r;
        if (oc >= g.c_out) break;
        int32_t acc = 0;
        for (int64_t q = 0; q < quads; ++q)
          for (int j = 0; j < kInt8Quad; ++j)
            acc += int32_t(a.packed[((b * quads + q) * kGemmMr + r) * kInt8Quad + j]) *
                   q_at(img, oy, ox, q * kInt8Quad + j);
        acc -= a.src_zero_point * a.w_sum[oc];
        const int64_t at = gemm_dst_at(g, img, oc, oy, ox);
        a.dst[at] = finish(float(acc) * a.dequant[oc], a.bias, oc, a.residual, at, a.act);
      }
  }
}

void linear_int8_panels_scalar(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float*) {
  const int64_t quads = gemm_int8_quads(s.in);
  const IndexRange panels = split_range((s.out + kLinearNr - 1) / kLinearNr, t);
  for (int64_t p = panels.begin; p < panels.end; ++p)
    for (int c = 0; c < kLinearNr; ++c) {
      const int64_t o = p * kLinearNr + c;
      if (o >= s.out) break;
      for (int r = 0; r < s.n; ++r) {
        int32_t acc = 0;
        for (int64_t i = 0; i < quads * kInt8Quad; ++i) {
          const int32_t x = i < s.in ? int8_quantize_u8(a.src[int64_t(r) * s.in + i], a.src_inv_scale, a.src_zero_point) : 0;
          acc += int32_t(a.packed[((p * quads + i / kInt8Quad) * kLinearNr + c) * kInt8Quad + i % kInt8Quad]) * x;
        }
        acc -= a.src_zero_point * a.w_sum[o];
        const int64_t at = int64_t(r) * s.out + o;
        a.dst[at] = finish(float(acc) * a.dequant[o], a.bias, o, a.residual, at, a.act);
      }
    }
}

}  // namespace m2d

// conv_transpose2d family (D1): dst = act(conv_transpose(src, W) + bias), NCHW, square kernel,
// symmetric padding, no output padding, dilation 1, groups 1 (torch.nn.ConvTranspose2d).
// out = (in - 1) * stride - 2 * pad + k. The reference takes W in PyTorch's layout
// [c_in][c_out][k][k]; fast variants take whatever their packer produced.
#pragma once

#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

struct ConvTranspose2dShape {
  int n, c_in, h, w, c_out, k, stride, pad;
  int out_h() const { return (h - 1) * stride - 2 * pad + k; }
  int out_w() const { return (w - 1) * stride - 2 * pad + k; }
  int64_t macs() const { return int64_t(n) * c_in * h * w * c_out * k * k; }  // scattered taps, incl. cropped
};

struct ConvTranspose2dArgs {
  const float* src;      // [n][c_in][h][w]
  const float* weights;  // reference: [c_in][c_out][k][k]
  const float* bias;     // [c_out] or null
  float* dst;            // [n][c_out][out_h][out_w]
  Activation act;
};

using ConvTranspose2dFn = void (*)(const ConvTranspose2dShape&, const ConvTranspose2dArgs&);

// The yardstick: gathers, per output plane, every input tap in (c_in, kh, kw, ih, iw) order.
void conv_transpose2d_f32_nchw_ref(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a);

}  // namespace m2d

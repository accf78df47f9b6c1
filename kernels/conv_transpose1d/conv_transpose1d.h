// conv_transpose1d family (D2, D3): dst = act(conv_transpose1d(src, W) + bias), NCW, symmetric
// padding, no output padding, dilation 1, groups 1 (torch.nn.ConvTranspose1d).
// out_w = (w - 1) * stride - 2 * pad + k. Reference weights: PyTorch's [c_in][c_out][k].
#pragma once

#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

struct ConvTranspose1dShape {
  int n, c_in, w, c_out, k, stride, pad;
  int out_w() const { return (w - 1) * stride - 2 * pad + k; }
  int64_t macs() const { return int64_t(n) * c_in * w * c_out * k; }
};

struct ConvTranspose1dArgs {
  const float* src;      // [n][c_in][w]
  const float* weights;  // reference: [c_in][c_out][k]
  const float* bias;     // [c_out] or null
  float* dst;            // [n][c_out][out_w]
  Activation act;
};

using ConvTranspose1dFn = void (*)(const ConvTranspose1dShape&, const ConvTranspose1dArgs&);

void conv_transpose1d_f32_ncw_ref(const ConvTranspose1dShape& s, const ConvTranspose1dArgs& a);

}  // namespace m2d

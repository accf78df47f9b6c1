// conv2d family: one signature for every variant (reference, AVX2, AVX-512, oneDNN).
// dst = act(conv(src, W) + bias + residual), NCHW activations.
// The reference takes W as plain OIHW [c_out][c_in][kh][kw]; fast variants take the blocked
// layout their packer produced at load time (conv2d_pack.h), so `weights` means "whatever this
// variant's packer returned" and is never repacked on the hot path.
#pragma once

#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

struct Conv2dShape {
  int n, c_in, h, w, c_out, kh, kw, stride, pad;  // symmetric padding, dilation 1, groups 1
  int out_h() const { return (h + 2 * pad - kh) / stride + 1; }
  int out_w() const { return (w + 2 * pad - kw) / stride + 1; }
  int64_t macs() const { return int64_t(n) * c_out * out_h() * out_w() * c_in * kh * kw; }
};

struct Conv2dArgs {
  const float* src;       // [n][c_in][h][w]
  const float* weights;   // reference: [c_out][c_in][kh][kw]; fast variants: their packed layout
  const float* bias;      // [c_out] or null
  const float* residual;  // [n][c_out][out_h][out_w] or null; added before the activation
  float* dst;             // [n][c_out][out_h][out_w]
  Activation act;
};

using Conv2dFn = void (*)(const Conv2dShape&, const Conv2dArgs&);

// The yardstick: plain loops, double accumulation-free fp32, obviously correct. Threads: none.
void conv2d_f32_nchw_ref(const Conv2dShape& s, const Conv2dArgs& a);

}  // namespace m2d

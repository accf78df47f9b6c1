// conv1d family (the 1x1 output layer of D2, D3): dst = act(conv1d(src, W) + bias), NCW,
// symmetric padding, dilation 1, groups 1 (torch.nn.Conv1d). Reference weights [c_out][c_in][k].
#pragma once

#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

struct Conv1dShape {
  int n, c_in, w, c_out, k, stride, pad;
  int out_w() const { return (w + 2 * pad - k) / stride + 1; }
  int64_t macs() const { return int64_t(n) * c_out * out_w() * c_in * k; }
};

struct Conv1dArgs {
  const float* src;      // [n][c_in][w]
  const float* weights;  // reference: [c_out][c_in][k]
  const float* bias;     // [c_out] or null
  float* dst;            // [n][c_out][out_w]
  Activation act;
};

using Conv1dFn = void (*)(const Conv1dShape&, const Conv1dArgs&);

void conv1d_f32_ncw_ref(const Conv1dShape& s, const Conv1dArgs& a);

}  // namespace m2d

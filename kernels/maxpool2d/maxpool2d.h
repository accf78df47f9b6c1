// maxpool2d family (E's stem): square window, symmetric padding that never wins (padding is
// -inf, as torch.nn.MaxPool2d), floor mode, NCHW.
#pragma once

#include <cstdint>

namespace m2d {

struct Maxpool2dShape {
  int n, c, h, w, k, stride, pad;  // pad <= k / 2, as torch requires
  int out_h() const { return (h + 2 * pad - k) / stride + 1; }
  int out_w() const { return (w + 2 * pad - k) / stride + 1; }
};

struct Maxpool2dArgs {
  const float* src;  // [n][c][h][w]
  float* dst;        // [n][c][out_h][out_w]
};

using Maxpool2dFn = void (*)(const Maxpool2dShape&, const Maxpool2dArgs&);

void maxpool2d_f32_nchw_ref(const Maxpool2dShape& s, const Maxpool2dArgs& a);

}  // namespace m2d

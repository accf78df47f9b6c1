// linear family (P): dst = act(src · Wᵀ + bias + residual), batch n (torch.nn.Linear).
// The reference takes W as PyTorch's [out][in]; fast variants take their packed layout.
#pragma once

#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

struct LinearShape {
  int n, in, out;
  int64_t macs() const { return int64_t(n) * in * out; }
};

struct LinearArgs {
  const float* src;       // [n][in]
  const float* weights;   // reference: [out][in]
  const float* bias;      // [out] or null
  const float* residual;  // [n][out] or null; added before the activation
  float* dst;             // [n][out]; must not alias src
  Activation act;
};

using LinearFn = void (*)(const LinearShape&, const LinearArgs&);

void linear_f32_ref(const LinearShape& s, const LinearArgs& a);

}  // namespace m2d

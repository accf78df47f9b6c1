// Elementwise operations and the activations every kernel epilogue applies (kernels/activation.h).
// Reference kernels; flat buffers of `count` floats, src and dst may alias. Threads: none.
#pragma once

#include <cmath>
#include <cstdint>

#include "kernels/activation.h"

namespace m2d {

// The one definition of each activation the reference kernels use, so that every family
// agrees bit for bit. sigmoid: 1 / (1 + exp(-v)), as torch.sigmoid in fp32.
inline float activate_ref(float v, Activation act) {
  switch (act) {
    case Activation::none: return v;
    case Activation::relu: return v > 0.f ? v : 0.f;
    case Activation::sigmoid: return 1.f / (1.f + std::exp(-v));
  }
  return v;
}

// dst[i] = act(src[i]); src, dst: [count].
void activation_f32_ref(int64_t count, const float* src, float* dst, Activation act);

// Row-wise softmax, max-subtracted: src, dst [rows][cols], cols >= 1.
void softmax_f32_ref(int64_t rows, int64_t cols, const float* src, float* dst);

// The Res-Att gate: dst[i] = shortcut[i] + h[i] * gate[i], or h[i] * gate[i] when shortcut is
// null. shortcut, h, gate, dst: [count]; dst may alias shortcut or h.
void gate_f32_ref(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst);

}  // namespace m2d

// Elementwise reference kernels: plain loops, fp32, no contraction (-ffp-contract=off).
#include "kernels/eltwise/eltwise.h"

namespace m2d {

void activation_f32_ref(int64_t count, const float* src, float* dst, Activation act) {
  for (int64_t i = 0; i < count; ++i) dst[i] = activate_ref(src[i], act);
}

void softmax_f32_ref(int64_t rows, int64_t cols, const float* src, float* dst) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* x = src + r * cols;
    float* y = dst + r * cols;
    float peak = x[0];
    for (int64_t c = 1; c < cols; ++c) peak = x[c] > peak ? x[c] : peak;
    // Sum in double: K = 1101 terms, and the probabilities feed log() in the decoder.
    double total = 0;
    for (int64_t c = 0; c < cols; ++c) {
      y[c] = std::exp(x[c] - peak);
      total += y[c];
    }
    const float inv = float(1.0 / total);
    for (int64_t c = 0; c < cols; ++c) y[c] *= inv;
  }
}

void gate_f32_ref(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst) {
  for (int64_t i = 0; i < count; ++i) {
    const float gated = h[i] * gate[i];
    dst[i] = shortcut ? shortcut[i] + gated : gated;
  }
}

}  // namespace m2d

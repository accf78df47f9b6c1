// BatchNorm folding (SPEC §2): at load time, BN(conv(x) + b) becomes conv'(x) + b' with
//   scale = gamma / sqrt(running_var + eps),  W' = W * scale[c],  b' = beta + (b - mean) * scale[c]
// for every output channel c. Computed in double, rounded once to fp32.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace m2d {

constexpr float kBatchNormEps = 1e-5f;  // SPEC §2; torch's default

struct BatchNormTensors {
  std::vector<float> weight, bias, running_mean, running_var;  // [channels] each
};

// Folds `bn` into a layer whose weights are laid out [outer][channels][inner]:
//   Conv2d [c_out][c_in][kh][kw]: outer = 1, inner = c_in*kh*kw
//   Linear [out][in]:             outer = 1, inner = in
//   ConvTranspose2d/1d [c_in][c_out][k...]: outer = c_in, inner = k*k (or k)
// `bias` is [channels] or empty (no bias: treated as zeros, and filled in).
// Throws Error(bad_file) naming `what` when sizes disagree or a running_var + eps is not > 0.
void fold_batchnorm(const std::string& what, std::vector<float>& weights, std::vector<float>& bias,
                    int64_t outer, int64_t channels, int64_t inner, const BatchNormTensors& bn,
                    float eps = kBatchNormEps);

// The first half of fold_batchnorm: validates, folds the bias (filled in when empty) and returns
// the per-channel scale gamma / sqrt(var + eps) in double. fold_batchnorm is this, then
// W'[o][c][i] = float(double(W[o][c][i]) * scale[c]); a layer that keeps its weights unfolded in
// 16 bits applies the same product when it widens them (kernels/eltwise/widen.h), bit for bit.
std::vector<double> fold_batchnorm_bias(const std::string& what, std::vector<float>& bias, int64_t channels,
                                        const BatchNormTensors& bn, float eps = kBatchNormEps);
// The second half: W'[o][c][i] = float(double(W[o][c][i]) * scale[c]).
void scale_weights(std::vector<float>& weights, int64_t outer, int64_t channels, int64_t inner,
                   const std::vector<double>& scale);

}  // namespace m2d

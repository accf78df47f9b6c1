#include "nets/bn_fold.h"

#include <cmath>

#include "common/error.h"

namespace m2d {

std::vector<double> fold_batchnorm_bias(const std::string& what, std::vector<float>& bias, int64_t channels,
                                        const BatchNormTensors& bn, float eps) {
  const auto size = [](const std::vector<float>& v) { return int64_t(v.size()); };
  if (size(bn.weight) != channels || size(bn.bias) != channels || size(bn.running_mean) != channels ||
      size(bn.running_var) != channels)
    throw Error(Status::bad_file, what + ": BatchNorm tensors are not all [" + std::to_string(channels) + "]");
  if (bias.empty()) bias.assign(size_t(channels), 0.f);
  if (size(bias) != channels)
    throw Error(Status::bad_file, what + ": bias has " + std::to_string(bias.size()) + " entries, expected " +
                                      std::to_string(channels));
  std::vector<double> scale(static_cast<size_t>(channels));
  for (int64_t c = 0; c < channels; ++c) {
    const double var = double(bn.running_var[c]) + double(eps);
    if (!(var > 0))
      throw Error(Status::bad_file, what + ": BatchNorm running_var[" + std::to_string(c) + "] = " +
                                        std::to_string(bn.running_var[c]) + " makes var + eps <= 0");
    scale[c] = double(bn.weight[c]) / std::sqrt(var);
    bias[c] = float(double(bn.bias[c]) + (double(bias[c]) - double(bn.running_mean[c])) * scale[c]);
  }
  return scale;
}

void fold_batchnorm(const std::string& what, std::vector<float>& weights, std::vector<float>& bias,
                    int64_t outer, int64_t channels, int64_t inner, const BatchNormTensors& bn,
                    float eps) {
  if (int64_t(weights.size()) != outer * channels * inner)
    throw Error(Status::bad_file, what + ": " + std::to_string(weights.size()) + " weights, expected " +
                                      std::to_string(outer * channels * inner) + " to fold BatchNorm into");
  scale_weights(weights, outer, channels, inner, fold_batchnorm_bias(what, bias, channels, bn, eps));
}

void scale_weights(std::vector<float>& weights, int64_t outer, int64_t channels, int64_t inner,
                   const std::vector<double>& scale) {
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t c = 0; c < channels; ++c) {
      float* w = weights.data() + (o * channels + c) * inner;
      for (int64_t i = 0; i < inner; ++i) w[i] = float(double(w[i]) * scale[c]);
    }
}

}  // namespace m2d

// Layer loading (read, fold BN, choose the kernel) and the single call site of every kernel.
// Every kernel chosen here is the reference; issue 3 adds the dispatch to fast variants.
#include "nets/layers.h"

namespace m2d {

BatchNormTensors read_batchnorm(const TensorReader& read, const std::string& prefix, int channels) {
  const std::vector<int64_t> shape = {channels};
  BatchNormTensors bn;
  bn.weight = read(prefix + ".weight", shape);
  bn.bias = read(prefix + ".bias", shape);
  bn.running_mean = read(prefix + ".running_mean", shape);
  bn.running_var = read(prefix + ".running_var", shape);
  return bn;
}

void Conv2dLayer::run(int n, const float* src, const float* residual, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, residual, dst, *ctx);
  Conv2dShape s = shape;
  s.n = n;
  fn(s, Conv2dArgs{src, weights.data(), bias.empty() ? nullptr : bias.data(), residual, dst, act});
}

void ConvTranspose2dLayer::run(int n, const float* src, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, dst, *ctx);
  ConvTranspose2dShape s = shape;
  s.n = n;
  fn(s, ConvTranspose2dArgs{src, weights.data(), bias.empty() ? nullptr : bias.data(), dst, act});
}

void ConvTranspose1dLayer::run(int n, const float* src, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, dst, *ctx);
  ConvTranspose1dShape s = shape;
  s.n = n;
  fn(s, ConvTranspose1dArgs{src, weights.data(), bias.empty() ? nullptr : bias.data(), dst, act});
}

void Conv1dLayer::run(int n, const float* src, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, dst, *ctx);
  Conv1dShape s = shape;
  s.n = n;
  fn(s, Conv1dArgs{src, weights.data(), bias.empty() ? nullptr : bias.data(), dst, act});
}

void LinearLayer::run(int n, const float* src, const float* residual, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, residual, dst, *ctx);
  LinearShape s = shape;
  s.n = n;
  fn(s, LinearArgs{src, weights.data(), bias.empty() ? nullptr : bias.data(), residual, dst, act});
}

void Maxpool2dLayer::run(int n, const float* src, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, dst, *ctx);
  Maxpool2dShape s = shape;
  s.n = n;
  fn(s, Maxpool2dArgs{src, dst});
}

void MeanLayer::run(int n, const float* src, float* dst, const ExecContext* ctx) const {
  if (ctx) return run_fast(n, src, dst, *ctx);
  fn(MeanShape{n * rows_per_sample, len}, MeanArgs{src, dst});
}

Conv2dLayer load_conv2d(const TensorReader& read, const std::string& name, const Conv2dShape& shape,
                        bool has_bias, const std::string& bn_prefix, Activation act) {
  Conv2dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_out, shape.c_in, shape.kh, shape.kw});
  if (has_bias) l.bias = read(name + ".bias", {shape.c_out});
  if (!bn_prefix.empty())
    fold_batchnorm(name, l.weights, l.bias, 1, shape.c_out, int64_t(shape.c_in) * shape.kh * shape.kw,
                   read_batchnorm(read, bn_prefix, shape.c_out));
  l.fn = conv2d_f32_nchw_ref;
  l.pack_fast();
  return l;
}

ConvTranspose2dLayer load_conv_transpose2d(const TensorReader& read, const std::string& name,
                                           const ConvTranspose2dShape& shape, bool has_bias,
                                           const std::string& bn_prefix, Activation act) {
  ConvTranspose2dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_in, shape.c_out, shape.k, shape.k});
  if (has_bias) l.bias = read(name + ".bias", {shape.c_out});
  if (!bn_prefix.empty())
    fold_batchnorm(name, l.weights, l.bias, shape.c_in, shape.c_out, int64_t(shape.k) * shape.k,
                   read_batchnorm(read, bn_prefix, shape.c_out));
  l.fn = conv_transpose2d_f32_nchw_ref;
  l.pack_fast();
  return l;
}

ConvTranspose1dLayer load_conv_transpose1d(const TensorReader& read, const std::string& name,
                                           const ConvTranspose1dShape& shape, Activation act) {
  ConvTranspose1dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_in, shape.c_out, shape.k});
  l.bias = read(name + ".bias", {shape.c_out});
  l.fn = conv_transpose1d_f32_ncw_ref;
  l.pack_fast();
  return l;
}

Conv1dLayer load_conv1d(const TensorReader& read, const std::string& name, const Conv1dShape& shape, Activation act) {
  Conv1dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_out, shape.c_in, shape.k});
  l.bias = read(name + ".bias", {shape.c_out});
  l.fn = conv1d_f32_ncw_ref;
  l.pack_fast();
  return l;
}

LinearLayer load_linear(const TensorReader& read, const std::string& name, const LinearShape& shape,
                        const std::string& bn_prefix, Activation act) {
  LinearLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.out, shape.in});
  l.bias = read(name + ".bias", {shape.out});
  if (!bn_prefix.empty())
    fold_batchnorm(name, l.weights, l.bias, 1, shape.out, shape.in, read_batchnorm(read, bn_prefix, shape.out));
  l.fn = linear_f32_ref;
  l.pack_fast();
  return l;
}

}  // namespace m2d

// Layer loading (read, fold BN, choose the kernel) and the single call site of every kernel.
// Every kernel chosen here is the reference; the fast backend's packing is in nets/fast_*.cpp.
#include "nets/layers.h"

#include "kernels/gemm_int8/gemm_int8.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "kernels/conv2d_mono/conv2d_mono.h"
#include "nets/weight_file.h"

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
  if (ctx) {
    run_fast(n, src, residual, dst, *ctx);
    if (ctx->observer) ctx->observer->conv2d(*this, n, src, residual, dst);
    return;
  }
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
  if (ctx) {
    run_fast(n, src, residual, dst, *ctx);
    if (ctx->observer) ctx->observer->linear(*this, n, src, residual, dst);
    return;
  }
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

namespace {

bool int8_weight(const TensorSource& src, const std::string& weight, Int8Stored& q);

// Which storage a weight gets: 16-bit panels for the fast backend when the source stores it in
// 16 bits and the storage allows it.
bool half_weight(const TensorSource& src, const std::string& weight, HalfType& type) {
  if (src.storage.precision == Precision::bf16 && precision_runs(Precision::bf16)) return false;  // finish(): bf16 panels
  Int8Stored unused;
  if (int8_weight(src, weight, unused)) return false;  // int8 panels
  return src.storage.fast && src.storage.half && src.stored_half && src.stored_half(weight, type);
}

void drop(std::vector<float>& v) { std::vector<float>().swap(v); }

// The weights after packing when the storage keeps no reference copy: back to the source, or freed.
void spend(const TensorSource& src, std::vector<float>& v) {
  if (src.recycle) src.recycle(std::move(v));
  drop(v);
}

// The int8 copy of a weight, where the model runs int8 and the source stores it so.
bool int8_weight(const TensorSource& src, const std::string& weight, Int8Stored& q) {
  return src.storage.fast && src.storage.precision == Precision::int8 && precision_runs(Precision::int8) &&
         src.stored_int8 && src.stored_int8(weight, q);
}

// Precision::bf16 keeps fp32 where the fp32 engine measured faster than the bf16 one
// (docs/precision.md): the stem on its single-channel engine fused with the max-pool.
bool keeps_fp32(const Conv2dLayer& l) {
  return !l.stored_16bit && best_isa() == Isa::avx512 && conv2d_mono_applies(l.shape, nullptr);
}
bool keeps_fp32(const LinearLayer&) { return false; }

// Precision::int8 keeps fp32 (on the file's int8 weights, dequantised) where the fp32 engine
// measured faster (docs/precision.md): the 3x3 stride-1 layers fp32 runs on Winograd F(4x4), 4x
// fewer multiplies than the direct int8 GEMM (E.s0.conv2 bs8 2.27 ms fp32 vs 3.43 int8).
bool int8_keeps_fp32(const Conv2dShape& s) {
  return best_isa() == Isa::avx512 && winograd_tile_for(s) == WinogradTile::f4x4;
}

// After packing: the reference's copy goes unless the storage keeps it.
template <class Layer>
void finish(Layer& l, const TensorSource& src) {
  const WeightStorage& storage = src.storage;
  if (!l.int8.empty()) {
    // int8 panels (load_*): nothing else to pack.
  } else if (storage.fast && storage.precision == Precision::bf16 && precision_runs(Precision::bf16) && !keeps_fp32(l)) {
    l.pack_bf16();
  } else if (storage.fast && l.half.empty()) {
    l.pack_fast();
  }
  if (!storage.reference) spend(src, l.weights);
}

}  // namespace

Int8Panels int8_panels(const std::string& what, int rows, int64_t k, const Int8Stored& q,
                       const std::vector<double>& bn_scale, bool linear) {
  if (int64_t(q.values.size()) != int64_t(rows) * k || int64_t(q.scale.size()) != rows)
    throw Error(Status::internal, what + ": int8 weights of " + std::to_string(q.values.size()) + " values and " +
                                      std::to_string(q.scale.size()) + " scales for " + std::to_string(rows) + " x " +
                                      std::to_string(k));
  Int8Panels p;
  p.w_sum.resize(size_t(rows));
  p.packed.resize(linear ? linear_int8_packed_bytes(int(k), rows) : gemm_int8_packed_bytes(rows, k));
  if (linear) linear_int8_pack(int(k), rows, q.values.data(), p.packed.data(), p.w_sum.data());
  else gemm_int8_pack(rows, k, q.values.data(), p.packed.data(), p.w_sum.data());
  for (int r = 0; r < rows; ++r)
    p.dequant.push_back(float(double(q.input_scale) * double(q.scale[size_t(r)]) * (bn_scale.empty() ? 1.0 : bn_scale[size_t(r)])));
  p.input_inv_scale = 1.f / q.input_scale;
  p.input_zero_point = q.input_zero_point;
  return p;
}

void HalfPanels::assign(const std::string& what, const std::vector<float>& packed, const std::vector<double>& bn_scale) {
  if (int64_t(packed.size()) != shape.floats())
    throw Error(Status::internal, what + ": " + std::to_string(packed.size()) + " packed weights, the panels hold " +
                                      std::to_string(shape.floats()));
  bits.resize(packed.size());
  for (size_t i = 0; i < packed.size(); ++i) {
    bits[i] = shape.type == HalfType::f16 ? f32_to_f16(packed[i]) : f32_to_bf16(packed[i]);
    const float back = half_to_f32_ref(bits[i], shape.type);
    if (!(back == packed[i]) && !(std::isnan(back) && std::isnan(packed[i])))
      throw Error(Status::internal, what + ": packed weight " + std::to_string(i) + " = " + std::to_string(packed[i]) +
                                        " is not a 16-bit value");
  }
  scale.clear();
  if (!bn_scale.empty()) {
    scale.assign(size_t(shape.blocks) * size_t(shape.width), 1.0);
    std::copy(bn_scale.begin(), bn_scale.end(), scale.begin());
  }
}

void HalfPanels::check(const ExecContext& ctx, int64_t b0, int64_t b1) const {
  const size_t need = size_t(b1 - b0) * size_t(shape.rows) * size_t(shape.width);
  if (!ctx.weights || ctx.weights_floats < need || b0 < 0 || b1 > shape.blocks || b0 >= b1)
    throw Error(Status::internal, "16-bit weights: the context's weight scratch holds " +
                                      std::to_string(ctx.weights_floats) + " floats, panels [" + std::to_string(b0) +
                                      ", " + std::to_string(b1) + ") need " + std::to_string(need));
}

void HalfPanels::widen_share(const ExecContext& ctx, const ThreadSplit& t, int64_t b0, int64_t b1) const {
  WidenShape part = shape;
  part.blocks = b1 - b0;
  const uint16_t* src = bits.data() + b0 * shape.rows * shape.width;
  const double* sc = scale.empty() ? nullptr : scale.data() + b0 * shape.width;
  const IndexRange r = split_range(part.blocks, t);
  widen_panels(ctx.isa, part, src, sc, ctx.weights, r.begin, r.end);
}

Conv2dLayer load_conv2d(const TensorSource& src, const std::string& name, const Conv2dShape& shape,
                        bool has_bias, const std::string& bn_prefix, Activation act) {
  const TensorReader& read = src.read;
  Conv2dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_out, shape.c_in, shape.kh, shape.kw});
  if (has_bias) l.bias = read(name + ".bias", {shape.c_out});
  std::vector<double> scale;
  if (!bn_prefix.empty()) scale = fold_batchnorm_bias(name, l.bias, shape.c_out, read_batchnorm(read, bn_prefix, shape.c_out));
  HalfType type;
  l.stored_16bit = src.stored_half && src.stored_half(name + ".weight", type);
  if (half_weight(src, name + ".weight", type)) l.pack_half(type, scale);  // from the unfolded weights
  Int8Stored q;
  if (int8_weight(src, name + ".weight", q)) {
    l.file_int8_input_scale = q.input_scale;
    l.file_int8_zero_point = q.input_zero_point;
    if (!int8_keeps_fp32(shape)) l.pack_int8(q, scale);
  }
  if (!scale.empty()) scale_weights(l.weights, 1, shape.c_out, int64_t(shape.c_in) * shape.kh * shape.kw, scale);
  l.fn = conv2d_f32_nchw_ref;
  finish(l, src);
  return l;
}

ConvTranspose2dLayer load_conv_transpose2d(const TensorSource& src, const std::string& name,
                                           const ConvTranspose2dShape& shape, bool has_bias,
                                           const std::string& bn_prefix, Activation act) {
  const TensorReader& read = src.read;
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
  if (src.storage.fast) l.pack_fast();
  if (!src.storage.reference) spend(src, l.weights);
  return l;
}

ConvTranspose1dLayer load_conv_transpose1d(const TensorSource& src, const std::string& name,
                                           const ConvTranspose1dShape& shape, Activation act) {
  const TensorReader& read = src.read;
  ConvTranspose1dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_in, shape.c_out, shape.k});
  l.bias = read(name + ".bias", {shape.c_out});
  l.fn = conv_transpose1d_f32_ncw_ref;
  if (src.storage.fast) l.pack_fast();
  if (!src.storage.reference) spend(src, l.weights);
  return l;
}

Conv1dLayer load_conv1d(const TensorSource& src, const std::string& name, const Conv1dShape& shape, Activation act) {
  const TensorReader& read = src.read;
  Conv1dLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.c_out, shape.c_in, shape.k});
  l.bias = read(name + ".bias", {shape.c_out});
  l.fn = conv1d_f32_ncw_ref;
  if (src.storage.fast) l.pack_fast();
  if (!src.storage.reference) spend(src, l.weights);
  return l;
}

LinearLayer load_linear(const TensorSource& src, const std::string& name, const LinearShape& shape,
                        const std::string& bn_prefix, Activation act) {
  const TensorReader& read = src.read;
  LinearLayer l;
  l.name = name;
  l.shape = shape;
  l.shape.n = 0;
  l.act = act;
  l.weights = read(name + ".weight", {shape.out, shape.in});
  l.bias = read(name + ".bias", {shape.out});
  std::vector<double> scale;
  if (!bn_prefix.empty()) scale = fold_batchnorm_bias(name, l.bias, shape.out, read_batchnorm(read, bn_prefix, shape.out));
  HalfType type;
  if (half_weight(src, name + ".weight", type)) l.pack_half(type, scale);
  Int8Stored q;
  if (int8_weight(src, name + ".weight", q)) l.pack_int8(q, scale);
  if (!scale.empty()) scale_weights(l.weights, 1, shape.out, shape.in, scale);
  l.fn = linear_f32_ref;
  finish(l, src);
  return l;
}

}  // namespace m2d

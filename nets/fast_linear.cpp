// The fast backend of LinearLayer: weights packed once at load as 32-column panels
// (kernels/linear/linear_pack.h), split across the context's threads.
#include <algorithm>
#include <vector>

#include "kernels/linear/linear_pack.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/linear_bf16/linear_bf16.h"
#include "nets/layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

}  // namespace

// ---- linear ----

void LinearLayer::pack_fast() {
  packed.assign(linear_packed_floats(shape.in, shape.out), 0.f);
  linear_pack_out_in(shape.in, shape.out, weights.data(), packed.data());
}

void LinearLayer::pack_bf16() {
  packed_bf16.assign(linear_bf16_packed_elems(shape.in, shape.out), 0);
  linear_bf16_pack_out_in(shape.in, shape.out, weights.data(), packed_bf16.data());
}

void LinearLayer::pack_int8(const Int8Stored& q, const std::vector<double>& bn_scale) {
  int8 = int8_panels(name, shape.out, shape.in, q, bn_scale, true);
}

size_t LinearLayer::scratch_floats() const {
  if (!int8.empty()) return linear_int8_scratch_floats(shape.in);
  return packed_bf16.empty() ? 0 : linear_bf16_scratch_floats(shape.in);
}

void LinearLayer::pack_half(HalfType type, const std::vector<double>& bn_scale) {
  std::vector<float> tmp(linear_packed_floats(shape.in, shape.out), 0.f);
  linear_pack_out_in(shape.in, shape.out, weights.data(), tmp.data());
  half.shape = WidenShape{(shape.out + kLinearNr - 1) / kLinearNr, shape.in, kLinearNr, type};
  half.assign(name, tmp, bn_scale);
}

void LinearLayer::run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const {
  const LinearShape s{n, shape.in, shape.out};
  if (!int8.empty()) {
    const LinearInt8Args a{src, int8.input_inv_scale, int8.input_zero_point, int8.packed.data(), int8.w_sum.data(),
                           int8.dequant.data(), or_null(bias), residual, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { linear_int8_panels(s, a, t, scratch); });
    return;
  }
  if (!packed_bf16.empty()) {
    const LinearBf16Args a{src, packed_bf16.data(), or_null(bias), residual, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { linear_bf16_panels(s, a, t, scratch); });
    return;
  }
  if (!half.empty()) {
    // 16-bit weights: each thread widens (and BN-scales) its share of the panels into the
    // context's weight scratch, a barrier, then the layer, in one region.
    half.check(ctx, 0, half.shape.blocks);
    const LinearArgs a{src, ctx.weights, or_null(bias), residual, dst, act};
    exec_parallel(ctx, [&](const ThreadSplit& t, float*) {
      half.widen_share(ctx, t, 0, half.shape.blocks);
      widen_barrier(t);
      linear_f32_panels(ctx.isa, s, a, t);
    });
    return;
  }
  const LinearArgs a{src, packed.data(), or_null(bias), residual, dst, act};
  exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
}

}  // namespace m2d

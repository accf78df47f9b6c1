// The fast backend of the convolution layers (Conv2dLayer, Conv1dLayer; nets/exec.h): OIHW
// weights packed once at load for the implicit-GEMM engine (kernels/conv2d/conv2d_pack.h) or, for
// the 3x3 stride-1 layers, the Winograd engine, or in an int8 model the int8 GEMM engine
// (kernels/gemm_int8/gemm_int8.h) for the layers the file stores in int8 (kernels/winograd/winograd.h), the stem's single
// input channel on its own engine (kernels/conv2d_mono/conv2d_mono.h), and
// run_fast, which splits the layer across the context's threads. The reference path
// (layers.cpp, `fn`) is untouched, so tests compare the two.
#include <algorithm>
#include <vector>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/winograd/winograd.h"
#include "nets/layers.h"
#include "nets/onednn_layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

GemmConvGeom conv1d_geom(const Conv1dShape& s) {
  GemmConvGeom g;
  g.n = s.n; g.c_in = s.c_in; g.h = 1; g.w = s.w; g.c_out = s.c_out;
  g.kh = 1; g.kw = s.k; g.stride = s.stride; g.pad_y = 0; g.pad_x = s.pad;
  g.out_h = 1; g.out_w = s.out_w();
  g.dst_row = g.out_w; g.dst_ch = g.out_w; g.dst_img = int64_t(g.out_w) * s.c_out;
  return g;
}

}  // namespace

// ---- conv2d ----

void Conv2dLayer::pack_fast() {
  // Winograd only where its AVX-512 engine runs: a run capped below AVX-512 (M2D_MAX_ISA, tests)
  // then takes its scalar twin, but a machine without AVX-512 keeps the GEMM engine's layout.
  // The choice depends on the shape, never on the batch: a phrase's bits stay batch-independent.
  winograd = !stored_16bit && best_isa() == Isa::avx512 ? winograd_tile_for(shape) : WinogradTile::none;
  if (winograd != WinogradTile::none) {
    packed.resize(winograd_packed_floats(winograd, shape.c_out, shape.c_in));  // the packing clears its padding
    winograd_pack_oihw(winograd, shape.c_out, shape.c_in, weights.data(), packed.data());
    return;
  }
  mono = !stored_16bit && conv2d_mono_applies(shape, nullptr);
  const int64_t k = int64_t(shape.c_in) * shape.kh * shape.kw;
  packed.resize(gemm_packed_floats(shape.c_out, k));  // every element written, padding rows as 0
  gemm_pack_oihw(shape.c_out, k, weights.data(), packed.data());
}

void Conv2dLayer::pack_bf16() {
  // Winograd where it applies (F(2x2) only: winograd_bf16_tile_for), as pack_fast chooses it.
  winograd = !stored_16bit && best_isa() == Isa::avx512 ? winograd_bf16_tile_for(shape) : WinogradTile::none;
  if (winograd != WinogradTile::none) {
    packed_bf16.assign(winograd_bf16_packed_elems(winograd, shape.c_out, shape.c_in), 0);
    winograd_bf16_pack_oihw(winograd, shape.c_out, shape.c_in, weights.data(), packed_bf16.data());
    return;
  }
  const int64_t k = int64_t(shape.c_in) * shape.kh * shape.kw;
  packed_bf16.assign(gemm_bf16_packed_elems(shape.c_out, k), 0);
  gemm_bf16_pack_oihw(shape.c_out, k, weights.data(), packed_bf16.data());
}

void Conv2dLayer::pack_int8(const Int8Stored& q, const std::vector<double>& bn_scale) {
  int8 = int8_panels(name, shape.c_out, int64_t(shape.c_in) * shape.kh * shape.kw, q, bn_scale, false);
}

void Conv2dLayer::pack_half(HalfType type, const std::vector<double>& bn_scale) {
  const int64_t k = int64_t(shape.c_in) * shape.kh * shape.kw;
  std::vector<float> tmp(gemm_packed_floats(shape.c_out, k), 0.f);
  gemm_pack_oihw(shape.c_out, k, weights.data(), tmp.data());
  half.shape = WidenShape{(shape.c_out + kGemmMr - 1) / kGemmMr, k, kGemmMr, type};
  half.assign(name, tmp, bn_scale);
}

size_t Conv2dLayer::widen_floats(size_t budget) const {
  if (half.empty()) return 0;
  const size_t panel = size_t(half.shape.rows) * size_t(half.shape.width);
  const size_t panels = std::min(size_t(half.shape.blocks), std::max<size_t>(1, budget / panel));
  return panels * panel;
}

size_t Conv2dLayer::scratch_floats() const {
  if (!int8.empty()) return gemm_int8_scratch_floats(conv2d_gemm_geom(shape));
  if (!packed_bf16.empty())
    return winograd != WinogradTile::none ? winograd_bf16_scratch_floats(winograd, shape)
                                          : gemm_bf16_scratch_floats(conv2d_gemm_geom(shape));
  if (winograd != WinogradTile::none) return winograd_scratch_floats(winograd, shape);
  const size_t gemm = gemm_scratch_floats(conv2d_gemm_geom(shape));  // also a mono layer's below AVX-512
  return mono ? std::max(gemm, conv2d_mono_maxpool_scratch_floats(shape)) : gemm;  // >= the unfused one's
}

bool Conv2dLayer::run_fast_with_maxpool(int n, const float* src, const Maxpool2dShape& pool, float* dst,
                                        const ExecContext& ctx) const {
#if M2D_HAS_AVX512
  if (!mono || ctx.isa != Isa::avx512 || ctx.dnnl || !conv2d_mono_maxpool_applies(shape, pool, nullptr)) return false;
  Conv2dShape s = shape;
  s.n = n;
  const Conv2dArgs a{src, packed.data(), or_null(bias), nullptr, dst, act};
  exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv2d_f32_mono_maxpool_avx512(s, a, t, scratch); });
  return true;
#else
  (void)n, (void)src, (void)pool, (void)dst, (void)ctx;
  return false;
#endif
}

void Conv2dLayer::run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const {
  if (onednn_run(ctx, *this, n, src, residual, dst)) return;  // Backend::onednn
  Conv2dShape s = shape;
  s.n = n;
  const GemmConvGeom g = conv2d_gemm_geom(s);
  if (!int8.empty()) {
    const GemmInt8Args a{src, int8.input_inv_scale, int8.input_zero_point, int8.packed.data(), int8.w_sum.data(),
                         int8.dequant.data(), or_null(bias), residual, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_int8(g, a, t, scratch); });
    return;
  }
  if (!packed_bf16.empty()) {
    const GemmBf16Args a{src, packed_bf16.data(), or_null(bias), residual, dst, act};
    if (winograd != WinogradTile::none)
      exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv2d_bf16_winograd(winograd, s, a, t, scratch); });
    else
      exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_bf16(g, a, t, scratch); });
    return;
  }
  if (!half.empty()) {
    // 16-bit weights: widened (and BN-scaled) into the context's weight scratch, as many whole
    // 8-channel panels at a time as it holds; each chunk is the same GEMM on a slice of the
    // output channels (dst, bias and residual offset by its first channel, dst_img unchanged),
    // so every output element is computed exactly as in one pass.
    const int64_t panel_floats = half.shape.rows * half.shape.width;
    const int64_t per = std::max<int64_t>(1, int64_t(ctx.weights_floats) / panel_floats);
    for (int64_t b0 = 0; b0 < half.shape.blocks; b0 += per) {
      const int64_t b1 = std::min(half.shape.blocks, b0 + per);
      const int oc0 = int(b0) * kGemmMr;
      GemmConvGeom gc = g;
      gc.c_out = std::min(shape.c_out, int(b1) * kGemmMr) - oc0;
      const int64_t at = int64_t(oc0) * g.dst_ch;
      half.check(ctx, b0, b1);
      const GemmConvArgs a{src, ctx.weights, bias.empty() ? nullptr : bias.data() + oc0,
                           residual ? residual + at : nullptr, dst + at, act};
      // One region per chunk: each thread widens its share, a barrier, then the GEMM.
      exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
        half.widen_share(ctx, t, b0, b1);
        widen_barrier(t);
        gemm_conv_f32(ctx.isa, gc, a, t, scratch);
      });
    }
    return;
  }
  if (winograd != WinogradTile::none) {
    const Conv2dArgs a{src, packed.data(), or_null(bias), residual, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv2d_f32_winograd(winograd, ctx.isa, s, a, t, scratch); });
    return;
  }
#if M2D_HAS_AVX512
  if (mono && ctx.isa == Isa::avx512) {
    const Conv2dArgs a{src, packed.data(), or_null(bias), residual, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv2d_f32_mono_avx512(s, a, t, scratch); });
    return;
  }
#endif
  const GemmConvArgs a{src, packed.data(), or_null(bias), residual, dst, act};
  exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_f32(ctx.isa, g, a, t, scratch); });
}

// ---- conv1d ----

void Conv1dLayer::pack_fast() {
  const int64_t k = int64_t(shape.c_in) * shape.k;
  packed.assign(gemm_packed_floats(shape.c_out, k), 0.f);
  gemm_pack_oihw(shape.c_out, k, weights.data(), packed.data());
}

size_t Conv1dLayer::scratch_floats() const { return gemm_scratch_floats(conv1d_geom(shape)); }

void Conv1dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  if (onednn_run(ctx, *this, n, src, dst)) return;  // Backend::onednn
  Conv1dShape s = shape;
  s.n = n;
  const GemmConvGeom g = conv1d_geom(s);
  const GemmConvArgs a{src, packed.data(), or_null(bias), nullptr, dst, act};
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_f32(ctx.isa, g, a, t, scratch); });
}

}  // namespace m2d

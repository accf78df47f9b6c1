// The fast backend of the transposed convolutions (ConvTranspose2dLayer, ConvTranspose1dLayer):
// stride^2 phase convolutions on the GEMM engine (kernels/conv_transpose2d/conv_transpose2d_pack.h),
// D1's 1x1-input first layer as a linear layer, and layers with c_out < 8 (D1's last, 64 -> 1)
// on the direct narrow kernel (kernels/conv_transpose2d/deconv_narrow.h), the k3 stride-1 layers
// (D1.4, D1.6) as 3x3 convolutions on the Winograd engine (kernels/winograd/winograd.h), and the
// stride-2 4x4 layers on 8x8+ planes (D1.3, D1.5) on its F(3x3, 2x2) twin
// (kernels/winograd/winograd_deconv.h).
#include <algorithm>
#include <vector>

#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"
#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/winograd/winograd.h"
#include "kernels/winograd/winograd_deconv.h"
#include "nets/layers.h"
#include "nets/onednn_layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

// D1's first layer reads a 1x1 input: every output pixel is its own weight column, so the layer
// is a linear layer [c_in] -> [c_out * k * k] (its weights already [c_in][c_out*k*k]).
bool deconv_is_linear(const ConvTranspose2dShape& s) { return s.h == 1 && s.w == 1 && s.pad == 0; }

// Several phases, several images, and one image's phase at least 8 column panels (256 output
// pixels) so that each image keeps both threads busy: D1.3 and D1.5 of the paper graph
// (m2d-bench deconv_f32_phases_per_image: D1.5 bs8 33.6 -> 29.3 ms, D1.3 25.3 -> 23.6 ms, 1 thread).
bool deconv_phases_per_image(const DeconvGeom& d) {
  return d.n > 1 && deconv_phase_count(d) > 1 && deconv_phase_geom(d, 0).cols() / d.n >= 8 * 32;
}

}  // namespace

// ---- conv_transpose2d ----

void ConvTranspose2dLayer::pack_fast() {
  if (deconv_is_linear(shape)) {
    const int out = shape.c_out * shape.k * shape.k;
    packed.assign(linear_packed_floats(shape.c_in, out), 0.f);
    linear_pack_in_out(shape.c_in, out, weights.data(), packed.data());
    if (!bias.empty()) {
      packed_bias.resize(size_t(out));
      for (int i = 0; i < out; ++i) packed_bias[size_t(i)] = bias[size_t(i / (shape.k * shape.k))];
    }
    return;
  }
  winograd = shape.k == 3 && shape.stride == 1 && shape.pad == 1 && best_isa() == Isa::avx512  // see Conv2dLayer::pack_fast
                 ? winograd_tile_for(winograd_shape())
                 : WinogradTile::none;
  if (winograd != WinogradTile::none) {
    packed.assign(winograd_packed_floats(winograd, shape.c_out, shape.c_in), 0.f);
    winograd_pack_transposed(winograd, shape.c_in, shape.c_out, weights.data(), packed.data());
    return;
  }
  // As the k3 layers: the choice depends on the shape and the machine, never on the batch.
  winograd_s2 = best_isa() == Isa::avx512 && winograd_deconv_applies(shape, nullptr);
  if (winograd_s2) {
    packed.assign(winograd_deconv_packed_floats(shape.c_in, shape.c_out), 0.f);
    winograd_deconv_pack(shape.c_in, shape.c_out, weights.data(), packed.data());
    return;
  }
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  if (deconv_narrow_applies(d)) {
    packed.assign(deconv_narrow_packed_floats(d), 0.f);
    deconv_narrow_pack(d, weights.data(), packed.data());
    return;
  }
  packed.assign(deconv_packed_floats(d), 0.f);
  deconv_pack(d, weights.data(), packed.data());
}

size_t ConvTranspose2dLayer::scratch_floats() const {
  if (deconv_is_linear(shape)) return 0;
  if (winograd != WinogradTile::none) return winograd_scratch_floats(winograd, winograd_shape());
  if (winograd_s2) return winograd_deconv_scratch_floats(shape);
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  return deconv_narrow_applies(d) ? deconv_narrow_scratch_floats(d) : deconv_scratch_floats(d);
}

void ConvTranspose2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  if (onednn_run(ctx, *this, n, src, dst)) return;  // Backend::onednn
  if (deconv_is_linear(shape)) {
    const LinearShape s{n, shape.c_in, shape.c_out * shape.k * shape.k};
    const LinearArgs a{src, packed.data(), or_null(packed_bias), nullptr, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
    return;
  }
  if (winograd != WinogradTile::none) {
    Conv2dShape s = winograd_shape();
    s.n = n;
    const Conv2dArgs a{src, packed.data(), or_null(bias), nullptr, dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv2d_f32_winograd(winograd, ctx.isa, s, a, t, scratch); });
    return;
  }
  if (winograd_s2) {
    ConvTranspose2dShape s = shape;
    s.n = n;
    const ConvTranspose2dArgs a{src, packed.data(), or_null(bias), dst, act};
    exec_parallel_balanced(ctx, [&](const ThreadSplit& t, float* scratch) { conv_transpose2d_f32_winograd(ctx.isa, s, a, t, scratch); });
    return;
  }
  DeconvGeom d = deconv_geom(shape);
  d.n = n;
  if (deconv_narrow_applies(d)) {
    exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
      deconv_narrow_f32(ctx.isa, d, src, packed.data(), or_null(bias), dst, act, t, scratch);
    });
    return;
  }
  if (deconv_phases_per_image(d)) {
    // Image by image: the stride^2 phases write interleaved pixels of the same cache lines, so
    // over the whole batch (D1.5 at batch 8: 16 MB) each line would come from memory once per
    // phase; one image's output (2 MB) stays in L2/L3 between its phases. Same sums, same bits.
    DeconvGeom one = d;
    one.n = 1;
    const int64_t in_img = int64_t(d.c_in) * d.h * d.w, out_img = int64_t(d.c_out) * d.out_h() * d.out_w();
    exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
      for (int img = 0; img < n; ++img)
        deconv_f32_phases(ctx.isa, one, src + img * in_img, packed.data(), or_null(bias), dst + img * out_img, act, t,
                          scratch);
    });
    return;
  }
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
    deconv_f32_phases(ctx.isa, d, src, packed.data(), or_null(bias), dst, act, t, scratch);
  });
}

// ---- conv_transpose1d ----

void ConvTranspose1dLayer::pack_fast() {
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  packed.assign(deconv_packed_floats(d), 0.f);
  deconv_pack(d, weights.data(), packed.data());
}

size_t ConvTranspose1dLayer::scratch_floats() const {
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  return deconv_scratch_floats(d);
}

void ConvTranspose1dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  if (onednn_run(ctx, *this, n, src, dst)) return;  // Backend::onednn
  DeconvGeom d = deconv_geom(shape);
  d.n = n;
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
    deconv_f32_phases(ctx.isa, d, src, packed.data(), or_null(bias), dst, act, t, scratch);
  });
}

}  // namespace m2d

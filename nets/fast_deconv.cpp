// The fast backend of the transposed convolutions (ConvTranspose2dLayer, ConvTranspose1dLayer):
// stride^2 phase convolutions on the GEMM engine (kernels/conv_transpose2d/conv_transpose2d_pack.h),
// D1's 1x1-input first layer as a linear layer, and layers with c_out < 8 (D1's last, 64 -> 1)
// on the direct narrow kernel (kernels/conv_transpose2d/deconv_narrow.h).
#include <algorithm>
#include <vector>

#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"
#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/linear/linear_pack.h"
#include "nets/layers.h"
#include "nets/onednn_layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

// D1's first layer reads a 1x1 input: every output pixel is its own weight column, so the layer
// is a linear layer [c_in] -> [c_out * k * k] (its weights already [c_in][c_out*k*k]).
bool deconv_is_linear(const ConvTranspose2dShape& s) { return s.h == 1 && s.w == 1 && s.pad == 0; }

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
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  return deconv_narrow_applies(d) ? deconv_narrow_scratch_floats(d) : deconv_scratch_floats(d);
}

void ConvTranspose2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  if (onednn_run(ctx, *this, n, src, dst)) return;  // Backend::onednn
  if (deconv_is_linear(shape)) {
    const LinearShape s{n, shape.c_in, shape.c_out * shape.k * shape.k};
    const LinearArgs a{src, packed.data(), or_null(packed_bias), nullptr, dst, act};
    exec_parallel(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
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

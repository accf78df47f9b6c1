// The fast backend of every layer (nets/exec.h): weights packed once at load (pack_fast), and
// run_fast, which splits the layer across the context's threads and calls the engine of the
// context's ISA. The reference path (layers.cpp, `fn`) is untouched, so tests compare the two.
#include <algorithm>
#include <cstring>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"
#include "kernels/linear/linear_pack.h"
#include "nets/layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

// D1's first layer reads a 1x1 input: every output pixel is its own weight column, so the layer
// is a linear layer [c_in] -> [c_out * k * k] (its weights already [c_in][c_out*k*k]).
bool deconv_is_linear(const ConvTranspose2dShape& s) { return s.h == 1 && s.w == 1 && s.pad == 0; }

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
  const int64_t k = int64_t(shape.c_in) * shape.kh * shape.kw;
  packed.assign(gemm_packed_floats(shape.c_out, k), 0.f);
  gemm_pack_oihw(shape.c_out, k, weights.data(), packed.data());
}

size_t Conv2dLayer::scratch_floats() const { return gemm_scratch_floats(conv2d_gemm_geom(shape)); }

void Conv2dLayer::run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const {
  Conv2dShape s = shape;
  s.n = n;
  const GemmConvGeom g = conv2d_gemm_geom(s);
  const GemmConvArgs a{src, packed.data(), or_null(bias), residual, dst, act};
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_f32(ctx.isa, g, a, t, scratch); });
}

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
  packed.assign(deconv_packed_floats(d), 0.f);
  deconv_pack(d, weights.data(), packed.data());
}

size_t ConvTranspose2dLayer::scratch_floats() const {
  if (deconv_is_linear(shape)) return 0;
  DeconvGeom d = deconv_geom(shape);
  d.n = 1;
  return deconv_scratch_floats(d);
}

void ConvTranspose2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  if (deconv_is_linear(shape)) {
    const LinearShape s{n, shape.c_in, shape.c_out * shape.k * shape.k};
    const LinearArgs a{src, packed.data(), or_null(packed_bias), nullptr, dst, act};
    exec_parallel(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
    return;
  }
  DeconvGeom d = deconv_geom(shape);
  d.n = n;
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
  DeconvGeom d = deconv_geom(shape);
  d.n = n;
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) {
    deconv_f32_phases(ctx.isa, d, src, packed.data(), or_null(bias), dst, act, t, scratch);
  });
}

// ---- conv1d ----

void Conv1dLayer::pack_fast() {
  const int64_t k = int64_t(shape.c_in) * shape.k;
  packed.assign(gemm_packed_floats(shape.c_out, k), 0.f);
  gemm_pack_oihw(shape.c_out, k, weights.data(), packed.data());
}

size_t Conv1dLayer::scratch_floats() const { return gemm_scratch_floats(conv1d_geom(shape)); }

void Conv1dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  Conv1dShape s = shape;
  s.n = n;
  const GemmConvGeom g = conv1d_geom(s);
  const GemmConvArgs a{src, packed.data(), or_null(bias), nullptr, dst, act};
  exec_parallel(ctx, [&](const ThreadSplit& t, float* scratch) { gemm_conv_f32(ctx.isa, g, a, t, scratch); });
}

// ---- linear ----

void LinearLayer::pack_fast() {
  packed.assign(linear_packed_floats(shape.in, shape.out), 0.f);
  linear_pack_out_in(shape.in, shape.out, weights.data(), packed.data());
}

void LinearLayer::run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const {
  const LinearShape s{n, shape.in, shape.out};
  const LinearArgs a{src, packed.data(), or_null(bias), residual, dst, act};
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
}

// ---- pools: the reference kernel on each thread's share of the planes (rows) ----

void Maxpool2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  const int64_t planes = int64_t(n) * shape.c;
  const int64_t in_plane = int64_t(shape.h) * shape.w, out_plane = int64_t(shape.out_h()) * shape.out_w();
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) {
    const IndexRange r = split_range(planes, t);
    if (r.size() <= 0) return;
    Maxpool2dShape s = shape;
    s.n = 1;
    s.c = int(r.size());
    fn(s, Maxpool2dArgs{src + r.begin * in_plane, dst + r.begin * out_plane});
  });
}

void MeanLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  const int64_t rows = int64_t(n) * rows_per_sample;
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) {
    const IndexRange r = split_range(rows, t);
    if (r.size() > 0) fn(MeanShape{r.size(), len}, MeanArgs{src + r.begin * len, dst + r.begin});
  });
}

}  // namespace m2d

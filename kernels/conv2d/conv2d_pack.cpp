// ISA-neutral half of the implicit-GEMM convolution engine: geometry, weight packing, the work
// split, panel segments, the scalar engine and the conv2d dispatch list. Compiled without ISA
// flags, so everything here runs on any x86-64.
#include "kernels/conv2d/conv2d_pack.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.h"

namespace m2d {

GemmConvGeom conv2d_gemm_geom(const Conv2dShape& s) {
  GemmConvGeom g;
  g.n = s.n; g.c_in = s.c_in; g.h = s.h; g.w = s.w;
  g.c_out = s.c_out; g.kh = s.kh; g.kw = s.kw; g.stride = s.stride; g.pad_y = s.pad; g.pad_x = s.pad;
  g.out_h = s.out_h(); g.out_w = s.out_w();
  g.dst_row = g.out_w;
  g.dst_ch = int64_t(g.out_h) * g.out_w;
  g.dst_img = g.dst_ch * g.c_out;
  return g;
}

size_t gemm_packed_floats(int c_out, int64_t k) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * kGemmMr * size_t(k);
}

size_t gemm_scratch_floats(const GemmConvGeom& g) {
  const size_t rows = size_t((g.c_out + kGemmMr - 1) / kGemmMr) * kGemmMr;
  return size_t(std::min<int64_t>(std::max<int64_t>(g.k(), 1), kGemmKc)) * kGemmNr + rows * kGemmNr;
}

void gemm_pack_oihw(int c_out, int64_t k, const float* oihw, float* packed) {
  const int blocks = (c_out + kGemmMr - 1) / kGemmMr;
  for (int b = 0; b < blocks; ++b)
    for (int64_t kk = 0; kk < k; ++kk)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = b * kGemmMr + r;
        packed[(int64_t(b) * k + kk) * kGemmMr + r] = oc < c_out ? oihw[int64_t(oc) * k + kk] : 0.f;
      }
}

GemmShare gemm_share(const GemmConvGeom& g, const ThreadSplit& t) {
  const int64_t panels = (g.cols() + kGemmNr - 1) / kGemmNr;
  const int64_t blocks = (g.c_out + kGemmMr - 1) / kGemmMr;
  GemmShare s;
  // Columns first: each thread packs only its own B. Rows when there are too few panels to share
  // evenly (the 4x4 layers at batch 1): both threads then pack the same B, which costs K x 32
  // copies against c_out/2 x K x 32 multiply-adds.
  if (t.count == 1 || panels % t.count == 0 || panels >= 4 * t.count || blocks < t.count) {
    s.panels = split_range(panels, t);
    s.row_blocks = {0, blocks};
  } else {
    s.panels = {0, panels};
    s.row_blocks = split_range(blocks, t);
  }
  return s;
}

GemmWork gemm_work(const GemmConvGeom& g, int threads) {
  GemmWork w;
  w.panels = (g.cols() + kGemmNr - 1) / kGemmNr;
  w.blocks = (g.c_out + kGemmMr - 1) / kGemmMr;
  if (threads <= 1 || w.panels == 0 || w.blocks == 0) return w;
  // A panel's B is packed once per thread for all of its parts, which needs the whole K in one
  // chunk; a deeper layer keeps whole panels.
  if (g.k() > kGemmKc) return w;
  // At least this many items per thread: what a faster thread can take over comes in pieces of
  // at most ~1/8 of a share (docs/decisions/002-conv-engine.md).
  constexpr int64_t kItemsPerThread = 8;
  // One panel (stage 3 and the F(2x2) layers at batch 1): items of two row blocks (the narrow
  // tile's pair). Their weights stream from DRAM, ~25 us per eighth of a share, and a thread that
  // takes one over packs nothing new (B is the same panel): per phrase the barrier waits of stage
  // 3 fell from ~160 to ~100 us, graph/EP/bs1 -0.9% (docs/decisions/002-conv-engine.md).
  if (w.panels == 1) {
    w.parts = std::max<int64_t>(1, w.blocks / 2);
    return w;
  }
  const int64_t want = kItemsPerThread * threads;
  w.parts = std::min(w.blocks, std::max<int64_t>(1, (want + w.panels - 1) / w.panels));
  return w;
}

bool gemm_panel_is_dense(const GemmConvGeom& g, int64_t col0) {
  const bool pointwise = g.kh == 1 && g.kw == 1 && g.stride == 1 && g.pad_y == 0 && g.pad_x == 0 &&
                         g.out_h == g.h && g.out_w == g.w;
  const int64_t plane_out = int64_t(g.out_h) * g.out_w;
  return pointwise && col0 / plane_out == (col0 + kGemmNr - 1) / plane_out && col0 + kGemmNr <= g.cols();
}

GemmNext gemm_next(const GemmConvGeom& g, const GemmWork& w, int64_t next_item, int64_t panel, GemmSegment* next_segs) {
  GemmNext n;
  if (next_item < 0) return n;
  n.item = next_item;
  n.panel = w.panel(next_item);
  n.rows = w.rows(next_item);
  n.new_panel = n.panel != panel;  // a next item of the same panel needs no B
  if (n.new_panel) {
    n.nseg = gemm_panel_segments(g, n.panel * kGemmNr, next_segs);
    n.dense = gemm_panel_is_dense(g, n.panel * kGemmNr);
  }
  return n;
}

int gemm_panel_segments(const GemmConvGeom& g, int64_t col0, GemmSegment* segs) {
  const int64_t plane = int64_t(g.out_h) * g.out_w, total = g.cols();
  int count = 0;
  for (int lane = 0; lane < kGemmNr && col0 + lane < total;) {
    const int64_t col = col0 + lane;
    const int img = int(col / plane);
    const int64_t p = col % plane;
    const int oy = int(p / g.out_w), ox = int(p % g.out_w);
    const int half_end = lane < 16 ? 16 : 32;
    int run = std::min<int64_t>({int64_t(g.out_w - ox), int64_t(half_end - lane), total - col});
    segs[count++] = {lane, lane + run, img, oy, ox};
    lane += run;
  }
  return count;
}

namespace {

// hint 0: into L2 (prefetcht2: src rows for the next chunk, which would evict the current B from
// L1), 3: into L1 (prefetcht0: what the next row block's epilogue reads).
inline void prefetch_span(const float* first, const float* last, int hint) {
  const uintptr_t end = reinterpret_cast<uintptr_t>(last);
  for (uintptr_t at = reinterpret_cast<uintptr_t>(first) & ~uintptr_t(63); at <= end; at += 64) {
    if (hint == 3) __builtin_prefetch(reinterpret_cast<const void*>(at), 0, 3);
    else __builtin_prefetch(reinterpret_cast<const void*>(at), 0, 1);
  }
}

}  // namespace

void gemm_prefetch_b(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, bool dense_1x1,
                     int64_t k0, int64_t k1) {
  if (k0 >= k1 || nseg <= 0) return;
  const int64_t plane = int64_t(g.h) * g.w;
  if (dense_1x1) {
    const float* base = src + int64_t(segs[0].img) * g.c_in * plane + int64_t(segs[0].oy) * g.w + segs[0].ox0;
    for (int64_t k = k0; k < k1; ++k) prefetch_span(base + k * plane, base + k * plane + kGemmNr - 1, 0);
    return;
  }
  if (g.kh == 1 && g.kw == 1) {  // 1x1 (strided): one row per channel, no tap bookkeeping
    for (int i = 0; i < nseg; ++i) {
      const GemmSegment& s = segs[i];
      const int y = s.oy * g.stride - g.pad_y;
      const int xa = std::max(0, s.ox0 * g.stride - g.pad_x);
      const int xb = std::min(g.w - 1, (s.ox0 + s.lane1 - s.lane0 - 1) * g.stride - g.pad_x);
      if (unsigned(y) >= unsigned(g.h) || xa > xb) continue;
      const float* row = src + int64_t(s.img) * g.c_in * plane + int64_t(y) * g.w;
      for (int64_t k = k0; k < k1; ++k) prefetch_span(row + k * plane + xa, row + k * plane + xb, 0);
    }
    return;
  }
  // One prefetch run per (channel, tap row) and segment: the kx taps of a row share its lines.
  const int taps = g.kh * g.kw;
  int ic = int(k0 / taps), ky = int(k0 % taps) / g.kw, kx = int(k0 % taps) % g.kw;
  for (int64_t k = k0; k < k1;) {
    const float* chan = src + int64_t(ic) * plane;
    for (int i = 0; i < nseg; ++i) {
      const GemmSegment& s = segs[i];
      const int y = s.oy * g.stride - g.pad_y + ky;
      if (unsigned(y) >= unsigned(g.h)) continue;
      const int xa = std::max(0, s.ox0 * g.stride - g.pad_x + kx);
      const int xb = std::min(g.w - 1, (s.ox0 + s.lane1 - s.lane0 - 1) * g.stride - g.pad_x + g.kw - 1);
      if (xa > xb) continue;
      const float* row = chan + int64_t(s.img) * g.c_in * plane + int64_t(y) * g.w;
      prefetch_span(row + xa, row + xb, 0);
    }
    k += g.kw - kx;  // the next tap row
    kx = 0;
    if (++ky == g.kh) ky = 0, ++ic;
  }
}

void gemm_prefetch_residual(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
                            int64_t block0, int64_t block1) {
  if (!a.residual) return;
  for (int64_t b = block0; b < block1; ++b)
    for (int r = 0; r < kGemmMr; ++r) {
      const int oc = int(b) * kGemmMr + r;
      if (oc >= g.c_out) return;
      for (int i = 0; i < nseg; ++i) {
        const GemmSegment& s = segs[i];
        const int64_t at = s.img * g.dst_img + oc * g.dst_ch + int64_t(s.oy * g.y_step + g.y_off) * g.dst_row +
                           int64_t(s.ox0) * g.x_step + g.x_off;
        prefetch_span(a.residual + at, a.residual + at + int64_t(s.lane1 - s.lane0 - 1) * g.x_step, 3);
      }
    }
}

void gemm_conv_f32_scalar(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float*) {
  const GemmShare share = gemm_share(g, t);
  const int64_t k_total = g.k(), total = g.cols(), plane = int64_t(g.out_h) * g.out_w;
  const int taps = g.kh * g.kw;
  for (int64_t col = share.panels.begin * kGemmNr; col < std::min(total, share.panels.end * kGemmNr); ++col) {
    const int img = int(col / plane);
    const int oy = int(col % plane / g.out_w), ox = int(col % plane % g.out_w);
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = int(b) * kGemmMr + r;
        if (oc >= g.c_out) break;
        float acc = 0.f;
        for (int64_t kk = 0; kk < k_total; ++kk) {
          const int ic = int(kk / taps), tap = int(kk % taps);
          const int y = oy * g.stride + tap / g.kw - g.pad_y, x = ox * g.stride + tap % g.kw - g.pad_x;
          if (y < 0 || y >= g.h || x < 0 || x >= g.w) continue;
          acc += a.packed[(b * k_total + kk) * kGemmMr + r] *
                 a.src[((int64_t(img) * g.c_in + ic) * g.h + y) * g.w + x];
        }
        const int64_t at = img * g.dst_img + oc * g.dst_ch + int64_t(oy * g.y_step + g.y_off) * g.dst_row +
                           ox * g.x_step + g.x_off;
        if (a.bias) acc += a.bias[oc];
        if (a.residual) acc += a.residual[at];
        if (a.act == Activation::relu) acc = acc > 0.f ? acc : 0.f;
        else if (a.act == Activation::sigmoid) acc = 1.f / (1.f + std::exp(-acc));
        a.dst[at] = acc;
      }
  }
}

void gemm_conv_f32(Isa isa, const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return gemm_conv_f32_avx512(g, a, t, scratch);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return gemm_conv_f32_avx2(g, a, t, scratch);
#endif
  gemm_conv_f32_scalar(g, a, t, scratch);
}

// ---- conv2d variants --------------------------------------------------------------------------

namespace {

bool conv2d_applies_any(const Conv2dShape&, std::string*) { return true; }

}  // namespace

void conv2d_f32_nchw_ref_split(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float*) {
  // The reference has no notion of threads: the first thread runs it whole.
  if (t.index == 0) conv2d_f32_nchw_ref(s, a);
}

void conv2d_f32_nchw_gemm_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  gemm_conv_f32_scalar(conv2d_gemm_geom(s), {a.src, a.weights, a.bias, a.residual, a.dst, a.act}, t, scratch);
}

#if M2D_HAS_AVX512
void conv2d_f32_nchw_gemm_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  gemm_conv_f32_avx512(conv2d_gemm_geom(s), {a.src, a.weights, a.bias, a.residual, a.dst, a.act}, t, scratch);
}
#endif
#if M2D_HAS_AVX2
void conv2d_f32_nchw_gemm_avx2(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  gemm_conv_f32_avx2(conv2d_gemm_geom(s), {a.src, a.weights, a.bias, a.residual, a.dst, a.act}, t, scratch);
}
#endif

const std::vector<Conv2dVariant>& conv2d_variants() {
  static const std::vector<Conv2dVariant> list = {
#define M2D_KERNEL(name, isa, layout, applies, scratch) {#name, isa, layout, name, applies, scratch},
#include "kernels/conv2d/conv2d.inc"
#undef M2D_KERNEL
  };
  return list;
}

const Conv2dVariant* conv2d_find(const std::string& name) {
  for (const Conv2dVariant& v : conv2d_variants())
    if (name == v.name) return &v;
  return nullptr;
}

void conv2d_validate(const Conv2dShape& s, const char* what) {
  const bool ok = s.n > 0 && s.c_in > 0 && s.h > 0 && s.w > 0 && s.c_out > 0 && s.kh > 0 && s.kw > 0 &&
                  s.stride > 0 && s.pad >= 0 && s.h + 2 * s.pad >= s.kh && s.w + 2 * s.pad >= s.kw;
  if (!ok)
    throw Error(Status::bad_argument,
                std::string(what) + ": conv2d shape n=" + std::to_string(s.n) + " c_in=" + std::to_string(s.c_in) +
                    " h=" + std::to_string(s.h) + " w=" + std::to_string(s.w) + " c_out=" + std::to_string(s.c_out) +
                    " k=" + std::to_string(s.kh) + "x" + std::to_string(s.kw) + " stride=" + std::to_string(s.stride) +
                    " pad=" + std::to_string(s.pad) +
                    " is not valid (sizes and stride must be > 0, pad >= 0, the padded input at least the kernel)");
}

const Conv2dVariant& conv2d_select(const Conv2dShape& s, Isa max_isa) {
  conv2d_validate(s, "conv2d_select");
  for (const Conv2dVariant& v : conv2d_variants()) {
    if (!cpu_supports(v.isa) || int(v.isa) > int(max_isa)) continue;
    if (v.applies(s, nullptr)) return v;
  }
  return conv2d_variants().back();
}

size_t conv2d_packed_floats(const Conv2dVariant& v, const Conv2dShape& s) {
  const int64_t k = int64_t(s.c_in) * s.kh * s.kw;
  if (v.layout == Conv2dLayout::winograd) return winograd_packed_floats(s.c_out, s.c_in);
  if (v.layout == Conv2dLayout::winograd43) return winograd43_packed_floats(s.c_out, s.c_in);
  return v.layout == Conv2dLayout::gemm8 ? gemm_packed_floats(s.c_out, k) : size_t(s.c_out) * size_t(k);
}

void conv2d_pack(const Conv2dVariant& v, const Conv2dShape& s, const float* oihw, float* packed) {
  const int64_t k = int64_t(s.c_in) * s.kh * s.kw;
  if (v.layout == Conv2dLayout::winograd) winograd_pack_oihw(s.c_out, s.c_in, oihw, packed);
  else if (v.layout == Conv2dLayout::winograd43) winograd43_pack_oihw(s.c_out, s.c_in, oihw, packed);
  else if (v.layout == Conv2dLayout::gemm8) gemm_pack_oihw(s.c_out, k, oihw, packed);
  else std::memcpy(packed, oihw, sizeof(float) * size_t(s.c_out) * size_t(k));
}

size_t conv2d_gemm_scratch_floats(const Conv2dShape& s) { return gemm_scratch_floats(conv2d_gemm_geom(s)); }

size_t conv2d_no_scratch(const Conv2dShape&) { return 0; }

size_t conv2d_scratch_floats(const Conv2dVariant& v, const Conv2dShape& s) { return v.scratch(s); }

}  // namespace m2d

// Fast conv2d variants: their packed weight layout, per-thread scratch, and the dispatch list
// (conv2d.inc). The reference (conv2d.h) stays the yardstick and the fallback.
//
// Every fast variant is an implicit GEMM on NCHW activations:
//   dst[img][oc][oy][ox] = act(sum_k A[oc][k] * B[k][col] + bias[oc] + residual)
// with k = (ic, ky, kx) and col = (img, oy, ox) running over the whole batch, so that the small
// late layers (4x4 pixels at batch 8 = 128 columns) still fill whole tiles. A = the weights,
// packed once at load as [ceil(c_out/8)][K][8] (zero rows past c_out); B = im2col of src, packed
// per thread on the fly, one 32-column panel and K-chunk at a time, into scratch near the core.
// The same engine runs transposed convolutions as stride^2 phase convolutions
// (kernels/conv_transpose/), through GemmConvGeom's signed padding and strided dst placement.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kernels/conv2d/conv2d.h"
#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"
#include "kernels/conv2d_mono/conv2d_mono.h"
#include "kernels/winograd/winograd.h"

namespace m2d {

constexpr int kGemmMr = 8;     // output channels per micro-tile: 8 broadcasts per k
constexpr int kGemmNr = 32;    // output columns per micro-tile: 2 zmm (4 ymm)
// K chunk: the B panel of a whole K (<= 4608 x 32 x 4 B = 576 KiB, in L2) is packed once, so each
// row block runs its whole K with the tile in registers and reads A strictly in memory order
// (the next row block's A follows), which the prefetchers stream from DRAM; 512 (B in L1/L2)
// lost on the big-weight layers once weights are cold (docs/decisions/002-conv-engine.md).
constexpr int kGemmKc = 4608;

// One implicit-GEMM convolution. src [n][c_in][h][w]; the GEMM's output grid is
// [n][c_out][out_h][out_w], and element (img, oc, oy, ox) lands at
//   dst[img * dst_img + oc * dst_ch + (oy * y_step + y_off) * dst_row + ox * x_step + x_off]
// (residual, when given, is read at the same place). Input row of tap ky for output row oy is
// oy * stride + ky - pad_y; pads may be negative or asymmetric (transposed-conv phases).
struct GemmConvGeom {
  int n = 0, c_in = 0, h = 0, w = 0;
  int c_out = 0, kh = 0, kw = 0, stride = 1, pad_y = 0, pad_x = 0;
  int out_h = 0, out_w = 0;
  int64_t dst_img = 0, dst_ch = 0;
  int dst_row = 0, y_step = 1, y_off = 0, x_step = 1, x_off = 0;
  int64_t k() const { return int64_t(c_in) * kh * kw; }
  int64_t cols() const { return int64_t(n) * out_h * out_w; }
  int64_t macs() const { return int64_t(c_out) * k() * cols(); }
};

struct GemmConvArgs {
  const float* src;       // [n][c_in][h][w]
  const float* packed;    // [ceil(c_out/8)][K][8], from gemm_pack_*
  const float* bias;      // [c_out] or null
  const float* residual;  // dst-shaped or null; added before the activation
  float* dst;
  Activation act;
};

// The geometry of a plain conv2d (dense NCHW dst).
GemmConvGeom conv2d_gemm_geom(const Conv2dShape& s);

// For the scalar twins: B's element at row kk (< k()) of column (img, oy, ox), 0 in the padding,
// and the dst (and residual) index of output (img, oc, oy, ox).
inline float gemm_im2col_at(const GemmConvGeom& g, const float* src, int img, int oy, int ox, int64_t kk) {
  const int taps = g.kh * g.kw, ic = int(kk / taps), tap = int(kk % taps);
  const int y = oy * g.stride + tap / g.kw - g.pad_y, x = ox * g.stride + tap % g.kw - g.pad_x;
  return y < 0 || y >= g.h || x < 0 || x >= g.w ? 0.f : src[((int64_t(img) * g.c_in + ic) * g.h + y) * g.w + x];
}
inline int64_t gemm_dst_at(const GemmConvGeom& g, int img, int oc, int oy, int ox) {
  return img * g.dst_img + oc * g.dst_ch + int64_t(oy * g.y_step + g.y_off) * g.dst_row + int64_t(ox) * g.x_step + g.x_off;
}

size_t gemm_packed_floats(int c_out, int64_t k);
// Per-thread scratch (floats, 64-byte aligned by the caller) for any split of `g`.
size_t gemm_scratch_floats(const GemmConvGeom& g);
// Packs A from OIHW weights [c_out][c_in][kh][kw] (conv2d).
void gemm_pack_oihw(int c_out, int64_t k, const float* oihw, float* packed);

// Which columns and row blocks thread t computes (panels of 32 columns x blocks of 8 channels).
struct GemmShare {
  IndexRange panels, row_blocks;
};
GemmShare gemm_share(const GemmConvGeom& g, const ThreadSplit& t);

struct GemmSegment;

// The fast GEMM engines' items (kernels/work_claims.h): each 32-column panel cut into `parts`
// ranges of row blocks, panel-major (item = panel * parts + part), so that a thread's own items
// are whole panels where there are enough of them (as gemm_share) and the rows of one panel
// otherwise (the 4x4 layers at batch 1), fine enough that a faster thread can take over some.
struct GemmWork {
  int64_t panels = 0, blocks = 0, parts = 1;
  int64_t items() const { return panels * parts; }
  int64_t panel(int64_t item) const { return item / parts; }
  IndexRange rows(int64_t item) const { return split_range(blocks, ThreadSplit{int(item % parts), int(parts)}); }
};
GemmWork gemm_work(const GemmConvGeom& g, int threads);

// Whether the panel at col0 of a 1x1 stride-1 layer lies inside one image (its B rows are then
// 32 consecutive floats of each channel plane).
bool gemm_panel_is_dense(const GemmConvGeom& g, int64_t col0);

// What an engine prefetches for while it runs an item of `panel`: the item this thread will
// likely run next (ClaimIterator::likely_next; -1: none) and, when that one is on another panel,
// the new panel's segments (written to next_segs) for its B and residual.
struct GemmNext {
  int64_t item = -1, panel = -1;
  IndexRange rows{};
  bool new_panel = false;  // on another panel: its B is prefetched during this item's last chunk
  bool dense = false;      // gemm_panel_is_dense of the new panel
  int nseg = 0;            // the new panel's segments in next_segs
};
GemmNext gemm_next(const GemmConvGeom& g, const GemmWork& w, int64_t next_item, int64_t panel, GemmSegment* next_segs);

// A run of columns of one panel that share (img, oy) with consecutive ox, inside one 16-lane
// half: the unit im2col loads with one masked load (stride 1) or gather.
struct GemmSegment {
  int lane0, lane1;  // [lane0, lane1) within the 32-column panel, never crossing lane 16
  int img, oy, ox0;
};
// Fills segs (room for 32) for the panel starting at column col0; returns how many.
int gemm_panel_segments(const GemmConvGeom& g, int64_t col0, GemmSegment* segs);

// Software prefetch (no effect on results): the src lines pack_b will read for rows [k0, k1) of
// the panel with these segments (the next B chunk, fetched while the current one is multiplied:
// the 4 KiB-strided channel rows defeat the hardware prefetcher). The engines spread these calls
// over their row-block loop.
void gemm_prefetch_b(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, bool dense_1x1,
                     int64_t k0, int64_t k1);
// The residual lines (if any) of row blocks [block0, block1): issued one row block ahead of the
// epilogue. In the graph the residual was written several layers earlier and comes from L3/DRAM:
// 75% of the epilogue's time was that load (perf, graph/EP/bs8). The AVX2 engine's; the AVX-512
// one prefetches only its direct path's 16 lines inline, this walk having cost it more than it
// saved (conv2d_avx512.cpp).
void gemm_prefetch_residual(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
                            int64_t block0, int64_t block1);

// The engines, one per ISA (only call one that cpu_supports()).
void gemm_conv_f32_avx512(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch);
void gemm_conv_f32_avx2(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch);
// Plain loops over the same geometry and packed layout: the scalar member of every family that
// runs on this engine, and the check that GemmConvGeom means what the fast engines think.
void gemm_conv_f32_scalar(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch);
// The engine for isa (which must be cpu_supports(); a build without it falls back to the next).
void gemm_conv_f32(Isa isa, const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch);

// ---- conv2d dispatch --------------------------------------------------------------------------

// What a variant's weights look like: OIHW, the GEMM engine's [c_out/8][K][8], or the Winograd
// engines' transformed [c_out/8][16][c_in][8] (F(2x2, 3x3)) and [c_out/8][36][c_in][8] (F(4x4,
// 3x3); kernels/winograd/winograd.h).
enum class Conv2dLayout { oihw, gemm8, winograd, winograd43 };
using Conv2dSplitFn = void (*)(const Conv2dShape&, const Conv2dArgs&, const ThreadSplit&, float* scratch);
using Conv2dApplies = bool (*)(const Conv2dShape&, std::string* why_not);
using Conv2dScratchFn = size_t (*)(const Conv2dShape&);  // floats per thread

struct Conv2dVariant {
  const char* name;
  Isa isa;
  Conv2dLayout layout;
  Conv2dSplitFn run;
  Conv2dApplies applies;
  Conv2dScratchFn scratch;
};

size_t conv2d_gemm_scratch_floats(const Conv2dShape& s);  // gemm_scratch_floats of its geometry
size_t conv2d_no_scratch(const Conv2dShape& s);           // 0

#define M2D_KERNEL(name, isa, layout, applies, scratch) \
  void name(const Conv2dShape&, const Conv2dArgs&, const ThreadSplit&, float* scratch);
#include "kernels/conv2d/conv2d.inc"
#undef M2D_KERNEL

// Every variant, fastest first (the order of conv2d.inc).
const std::vector<Conv2dVariant>& conv2d_variants();
const Conv2dVariant* conv2d_find(const std::string& name);  // null when unknown
// The first variant the CPU runs (capped at max_isa) that takes s; the reference always does.
// Throws Error(bad_argument) when s itself is invalid (non-positive sizes, empty output).
const Conv2dVariant& conv2d_select(const Conv2dShape& s, Isa max_isa);
void conv2d_validate(const Conv2dShape& s, const char* what);

size_t conv2d_packed_floats(const Conv2dVariant& v, const Conv2dShape& s);
void conv2d_pack(const Conv2dVariant& v, const Conv2dShape& s, const float* oihw, float* packed);
size_t conv2d_scratch_floats(const Conv2dVariant& v, const Conv2dShape& s);  // per thread

}  // namespace m2d

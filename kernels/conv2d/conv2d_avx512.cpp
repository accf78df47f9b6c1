// Implicit-GEMM convolution engine, AVX-512 (F, BW, DQ, VL). src/dst NCHW, weights packed
// [ceil(c_out/8)][K][8] by gemm_pack_*; see conv2d_pack.h for the geometry.
// Tile: 8 output channels x 32 columns = 16 zmm accumulators; per k: 2 loads of B, 8 broadcast
// FMAs folded into the FMA's memory operand. K is walked in chunks of kGemmKc: the packed B
// chunk (64 KiB, L1 and L2) is reused by every row block of this thread's share runs over it; the 8x32
// partial sums live in a per-thread panel buffer between chunks, and the epilogue (bias,
// residual, activation) runs once per panel, writing each segment with one masked store (two for
// the every-other-column dst of stride-2 transposed-conv phases, a scatter for other strides).
// Channel tails are zero rows of A; column tails are masked lanes of B and of the store, so no
// tail loop exists.
// Checked against conv2d_f32_nchw_ref and gemm_conv_f32_scalar (tests/kernels/test_conv2d.cpp).
#include <immintrin.h>

// gcc 12's intrinsics pass _mm512_undefined_ps() as the unused source of masked builtins
// (_mm512_max_ps, _mm512_alignr_epi32), which -Wmaybe-uninitialized then reports in every
// caller: a known false positive of that header, silenced for this file only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>
#include <cmath>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/activation_avx512.h"
#include "kernels/conv2d/gemm_micro_avx512.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

// pack_b's tabled path (stride 1, small kernels) takes panels of up to this many row segments: a
// 4x4 plane's panel has 8 (two images); measured against gathers for 4-8 segments: D1.2 bs8 -7%,
// E.s3.conv1 and conv2 at batch 1 -5 to -10% (1 thread).
constexpr int kTableSegs = 8;

inline __mmask16 lane_mask(int lo, int hi) {  // lanes [lo, hi) of 16, hi > lo
  return __mmask16(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

static_assert(avx512_micro::kMr == kGemmMr && avx512_micro::kNr == kGemmNr, "one tile size for both engines");
using avx512_micro::kPrefetchA;
using avx512_micro::micro_8x32;  // c [8][32] (+)= a [kc][8] x b [kc][32]

using avx512_micro::micro_16x16;  // two row blocks x 16 columns (narrow panels)
using avx512_micro::micro_8x16;   // one row block x 16 columns

// One channel's plane of up to 64 floats in registers (lanes past the plane zero, never read).
struct SmallPlane {
  __m512 r[4];
};

inline SmallPlane load_small_plane(const float* p, int floats) {
  SmallPlane v;
  for (int i = 0; i < 4; ++i) {
    const int left = floats - 16 * i;
    v.r[i] = left >= 16 ? _mm512_loadu_ps(p + 16 * i)
             : left > 0 ? _mm512_maskz_loadu_ps(__mmask16((1u << left) - 1u), p + 16 * i)
                        : _mm512_setzero_ps();
  }
  return v;
}

// Lane l = element idx[l] of the plane where m has bit l, zero elsewhere. hi: lanes whose idx is
// in the upper 32 floats.
inline __m512 pick(const SmallPlane& v, int vecs, __m512i idx, __mmask16 m, __mmask16 hi) {
  if (vecs == 1) return _mm512_maskz_permutexvar_ps(m, idx, v.r[0]);
  const __m512 lo = _mm512_maskz_permutex2var_ps(m, v.r[0], idx, v.r[1]);
  if (vecs == 2) return lo;
  const __m512 up = _mm512_maskz_permutex2var_ps(m, v.r[2], idx, v.r[3]);
  return _mm512_mask_blend_ps(hi, lo, up);
}

// im2col for panels whose each 16-lane half is one whole image of a 4x4 output from an input plane
// of at most 64 pixels (stage 3 and its strided entry, D1.1's phases; at batch 1 one half, at
// batch 8 two): a channel's plane is loaded once into at most 4 registers and each tap's row is
// one permute of it with the tap's zero mask (the same for every channel and image), instead of
// a masked load per image row (4 per half) or a gather. Same elements, same zeros: B is equal.
// Measured: the pack of the stage-3 3x3 layers was 8-25% of their time at batch 1.
bool pack_b_small_images(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, int64_t k0,
                         int64_t k1, float* bbuf) {
  const int plane = g.h * g.w, taps = g.kh * g.kw;
  if (g.out_h * g.out_w != 16 || plane > 64 || taps > 16 || nseg == 0) return false;
  int img[2] = {-1, -1};
  for (int i = 0; i < nseg; ++i) {  // every segment: lane - 16 h == oy * out_w + ox of its image
    const GemmSegment& sg = segs[i];
    const int h = sg.lane0 >> 4;
    if (sg.oy * g.out_w + sg.ox0 != sg.lane0 - 16 * h || (img[h] >= 0 && img[h] != sg.img)) return false;
    img[h] = sg.img;
  }
  if (img[0] < 0 || segs[nseg - 1].lane1 != (img[1] >= 0 ? 32 : 16)) return false;
  alignas(64) int32_t idx[16][16];
  __mmask16 valid[16], hi[16];
  for (int t = 0; t < taps; ++t) {
    const int ky = t / g.kw, kx = t % g.kw;
    unsigned m = 0, up = 0;
    for (int l = 0; l < 16; ++l) {
      const int y = (l / g.out_w) * g.stride - g.pad_y + ky, x = (l % g.out_w) * g.stride - g.pad_x + kx;
      const bool in = unsigned(y) < unsigned(g.h) && unsigned(x) < unsigned(g.w);
      const int e = in ? y * g.w + x : 0;
      idx[t][l] = e & 31;
      m |= unsigned(in) << l;
      up |= unsigned(e >= 32) << l;
    }
    valid[t] = __mmask16(m);
    hi[t] = __mmask16(up);
  }
  const int vecs = (plane + 15) / 16 > 2 ? 4 : (plane + 15) / 16;
  const int64_t img_stride = int64_t(g.c_in) * plane;
  int ic = int(k0 / taps), t = int(k0 % taps);
  SmallPlane p0 = load_small_plane(src + img[0] * img_stride + int64_t(ic) * plane, plane), p1{};
  if (img[1] >= 0) p1 = load_small_plane(src + img[1] * img_stride + int64_t(ic) * plane, plane);
  for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
    const __m512i ix = _mm512_load_si512(idx[t]);
    _mm512_store_ps(bbuf, pick(p0, vecs, ix, valid[t], hi[t]));
    _mm512_store_ps(bbuf + 16, img[1] >= 0 ? pick(p1, vecs, ix, valid[t], hi[t]) : _mm512_setzero_ps());
    if (++t == taps && k + 1 < k1) {
      t = 0, ++ic;
      p0 = load_small_plane(src + img[0] * img_stride + int64_t(ic) * plane, plane);
      if (img[1] >= 0) p1 = load_small_plane(src + img[1] * img_stride + int64_t(ic) * plane, plane);
    }
  }
  return true;
}

// im2col for stride-2 layers 1 or 3 taps wide with up to kTableSegs segments (E's strided 3x3
// and 1x1 entries of stages 1 and 2; stage 3's go through pack_b_small_images at batch 1): lane
// l of a segment reads column base + kx + 2 l of its input row, so each (channel, kernel row)
// of a segment is one window of 33 floats, loaded with masks that zero the padding columns
// (fixed per panel, like the stride-1 table below), and its kw B rows are two-source permutes
// of it: even elements for kx = 0, odd for kx = 1, and kx = 2 the kx = 0 row moved by one lane
// with element 32 in the last. The general loop below decided bounds per segment, tap and k
// row (and 4+ segments took gathers): skipping the pack altogether (timing only) made
// E.s1.b0.conv2 19% and E.s2.b0.conv2 14% faster at batch 1, 18% / 13% at batch 8. The same
// lanes read the same elements, so B is equal.
bool pack_b_stride2(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, int64_t k0,
                    int64_t k1, float* bbuf) {
  if (g.stride != 2 || (g.kw != 1 && g.kw != 3) || nseg == 0 || nseg > kTableSegs) return false;
  const int64_t plane = int64_t(g.h) * g.w;
  struct Window {
    int64_t img;       // src index of this segment's image, channel 0
    int y0;            // input row of kernel row 0
    int base;          // input column of window element 0 (lane 0, kx = 0)
    int half;
    __mmask16 lanes;   // the segment's lanes
    __mmask16 m0, m1;  // window elements 0-15 / 16-31 the lanes read that lie inside the row
    __mmask16 m32;     // element 32 (kx = 2 of lane 15), if read and inside the row
  } win[kTableSegs];
  for (int i = 0; i < nseg; ++i) {
    const GemmSegment& sg = segs[i];
    const int half = sg.lane0 >> 4, l0 = sg.lane0 & 15, l1 = sg.lane1 - 16 * half;
    const int base = sg.ox0 * 2 - g.pad_x - 2 * l0;
    // Elements [2 l0, 2 (l1 - 1) + kw - 1] are read; those whose column lies outside [0, w) are zeros.
    const int first = std::max(2 * l0, -base), last = std::min(2 * (l1 - 1) + g.kw - 1, g.w - 1 - base);
    uint64_t bits = 0;
    for (int e = first; e <= last; ++e) bits |= uint64_t(1) << e;
    win[i] = {int64_t(sg.img) * g.c_in * plane, sg.oy * 2 - g.pad_y, base, half, lane_mask(l0, l1),
              __mmask16(bits & 0xffff), __mmask16((bits >> 16) & 0xffff), __mmask16((bits >> 32) & 1)};
  }
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
  const int kw = g.kw;
  // Rows of B come in groups of kw (one channel, one kernel row); a chunk may start or end inside one.
  for (int64_t grp = k0 / kw; grp * kw < k1; ++grp) {
    const int ic = int(grp / g.kh), ky = int(grp % g.kh);
    __m512 v[3][2];
    for (auto& t : v) t[0] = t[1] = _mm512_setzero_ps();
    for (int i = 0; i < nseg; ++i) {
      const Window& w = win[i];
      const int y = w.y0 + ky;
      if (unsigned(y) >= unsigned(g.h)) continue;  // a padding row: zeros
      const float* row = src + w.img + int64_t(ic) * plane + int64_t(y) * g.w + w.base;
      const __m512 lo = _mm512_maskz_loadu_ps(w.m0, row), hi = _mm512_maskz_loadu_ps(w.m1, row + 16);
      const __m512 t0 = _mm512_permutex2var_ps(lo, even, hi);
      v[0][w.half] = _mm512_mask_mov_ps(v[0][w.half], w.lanes, t0);
      if (kw == 3) {
        v[1][w.half] = _mm512_mask_mov_ps(v[1][w.half], w.lanes, _mm512_permutex2var_ps(lo, odd, hi));
        const __m512 e32 = _mm512_maskz_loadu_ps(w.m32, row + 32);
        const __m512 t2 = _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(e32), _mm512_castps_si512(t0), 1));
        v[2][w.half] = _mm512_mask_mov_ps(v[2][w.half], w.lanes, t2);
      }
    }
    for (int kx = 0; kx < kw; ++kx) {
      const int64_t k = grp * kw + kx;
      if (k < k0 || k >= k1) continue;
      float* out = bbuf + (k - k0) * kGemmNr;
      _mm512_store_ps(out, v[kx][0]);
      _mm512_store_ps(out + 16, v[kx][1]);
    }
  }
  return true;
}

// im2col of rows [k0, k1) of B for one panel into bbuf [k1-k0][32]; lanes no segment covers
// (past the last column) and taps in the padding are zeros.
void pack_b(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, bool dense_1x1,
            int64_t k0, int64_t k1, float* bbuf) {
  const int64_t plane = int64_t(g.h) * g.w;
  if (dense_1x1) {
    // 1x1, stride 1, no padding, 32 columns in one image: B's rows are slices of src's planes.
    const float* base = src + int64_t(segs[0].img) * g.c_in * plane + int64_t(segs[0].oy) * g.w + segs[0].ox0;
    for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
      const float* row = base + k * plane;
      _mm512_store_ps(bbuf, _mm512_loadu_ps(row));
      _mm512_store_ps(bbuf + 16, _mm512_loadu_ps(row + 16));
    }
    return;
  }
  const int taps_all = g.kh * g.kw;
  if (pack_b_small_images(g, src, segs, nseg, k0, k1, bbuf)) return;
  if (pack_b_stride2(g, src, segs, nseg, k0, k1, bbuf)) return;
  // Stride 1, a small kernel, up to kTableSegs segments (the transposed convs' 2x2 phases, the
  // 3x3 and 1x1 layers on 4x4 and 8x8 planes): per (tap, segment) the load's offset within a
  // channel plane and its lane mask are the same for every input channel, so they are tabled once
  // per panel and each k row is one masked load per segment (the general loop below recomputes
  // the bounds per segment and row: pack_b was 19% of D1.5; the gathers below were slower from 4
  // segments up). The same lanes read the same elements: B is equal.
  if (g.stride == 1 && taps_all <= 16 && nseg <= kTableSegs) {
    int64_t off[16][kTableSegs];
    __mmask16 msk[16][kTableSegs];
    int nseg0 = 0;  // segments are in lane order: [0, nseg0) fill the first half
    for (int i = 0; i < nseg; ++i) {
      const GemmSegment& sg = segs[i];
      const int half = sg.lane0 >> 4, l0 = sg.lane0 & 15, l1 = sg.lane1 - 16 * half;
      nseg0 += half == 0;
      for (int t = 0; t < taps_all; ++t) {
        const int ky = t / g.kw, kx = t % g.kw;
        const int y = sg.oy - g.pad_y + ky, x0 = sg.ox0 - g.pad_x + kx;  // input row; column of lane l0
        const int lo = std::max(l0, l0 - x0), hi = std::min(l1, l0 - x0 + g.w);
        const bool any = unsigned(y) < unsigned(g.h) && lo < hi;
        msk[t][i] = any ? lane_mask(lo, hi) : __mmask16(0);
        off[t][i] = int64_t(sg.img) * g.c_in * plane + (any ? int64_t(y) * g.w + (x0 - l0) : 0);
      }
    }
    int ic = int(k0 / taps_all), t = int(k0 % taps_all);
    for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
      const float* chan = src + int64_t(ic) * plane;
      __m512 v0 = _mm512_setzero_ps(), v1 = _mm512_setzero_ps();
      for (int i = 0; i < nseg0; ++i)
        if (msk[t][i]) v0 = _mm512_mask_loadu_ps(v0, msk[t][i], chan + off[t][i]);
      for (int i = nseg0; i < nseg; ++i)
        if (msk[t][i]) v1 = _mm512_mask_loadu_ps(v1, msk[t][i], chan + off[t][i]);
      _mm512_store_ps(bbuf, v0);
      _mm512_store_ps(bbuf + 16, v1);
      if (++t == taps_all) t = 0, ++ic;
    }
    return;
  }
  // Small planes with strides or more segments: one gather per half and k row
  // from a per-panel table of src offsets (relative to channel ic's plane of image 0) per tap,
  // instead of a masked load per segment.
  if (nseg >= 4 && taps_all <= 9 && int64_t(g.n) * g.c_in * plane < (int64_t(1) << 31)) {
    alignas(64) int32_t idx[9][kGemmNr];
    __mmask16 msk[9][2];
    for (int t = 0; t < taps_all; ++t) {
      const int ky = t / g.kw, kx = t % g.kw;
      uint32_t bits = 0;
      for (int l = 0; l < kGemmNr; ++l) idx[t][l] = 0;
      for (int i = 0; i < nseg; ++i) {
        const GemmSegment& sg = segs[i];
        const int y = sg.oy * g.stride - g.pad_y + ky;
        for (int l = sg.lane0; l < sg.lane1; ++l) {
          const int x = (sg.ox0 + l - sg.lane0) * g.stride - g.pad_x + kx;
          if (unsigned(y) >= unsigned(g.h) || unsigned(x) >= unsigned(g.w)) continue;
          idx[t][l] = int32_t(int64_t(sg.img) * g.c_in * plane + int64_t(y) * g.w + x);
          bits |= 1u << l;
        }
      }
      msk[t][0] = __mmask16(bits & 0xffff);
      msk[t][1] = __mmask16(bits >> 16);
    }
    // A narrow panel (no column in the second half: stage 3 at batch 1) skips that half's gather,
    // which costs nearly a full one even with an empty mask (E.s3.b0.conv2 packs 4608 rows).
    const bool upper = segs[nseg - 1].lane1 > 16;
    int ic = int(k0 / taps_all), t = int(k0 % taps_all);
    for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
      const float* chan = src + int64_t(ic) * plane;
      _mm512_store_ps(bbuf, _mm512_mask_i32gather_ps(_mm512_setzero_ps(), msk[t][0], _mm512_load_si512(idx[t]), chan, 4));
      _mm512_store_ps(bbuf + 16, upper ? _mm512_mask_i32gather_ps(_mm512_setzero_ps(), msk[t][1],
                                                                  _mm512_load_si512(idx[t] + 16), chan, 4)
                                       : _mm512_setzero_ps());
      if (++t == taps_all) t = 0, ++ic;
    }
    return;
  }
  // Per-segment constants hoisted out of the K loop; (ic, ky, kx) advance without divisions.
  struct Pre {
    const float* img;  // src plane of channel 0 of this segment's image
    int y0, x0;        // input row and column of tap (0, 0) for lane l0
    int half, l0, l1;
    // Stride 2, all lanes inside the row: the loads' masks (elements 2 l0 .. 2 (l1 - 1) of the
    // 32-float window at row + x0 - 2 l0) and the lanes, fixed per segment.
    __mmask16 lo_m, hi_m, lanes;
  } pre[kGemmNr];
  for (int i = 0; i < nseg; ++i) {
    const GemmSegment& s = segs[i];
    const int half = s.lane0 >> 4, l0 = s.lane0 & 15, l1 = s.lane1 - 16 * half;
    const int first = 2 * l0, last = 2 * (l1 - 1);  // window elements the lanes read
    const __mmask16 lo_m = first < 16 ? lane_mask(first, std::min(16, last + 1)) : __mmask16(0);
    const __mmask16 hi_m = last >= 16 ? lane_mask(std::max(0, first - 16), last - 15) : __mmask16(0);
    pre[i] = {src + int64_t(s.img) * g.c_in * plane, s.oy * g.stride - g.pad_y, s.ox0 * g.stride - g.pad_x,
              half, l0, l1, lo_m, hi_m, lane_mask(l0, l1)};
  }
  const int taps = g.kh * g.kw;
  int ic = int(k0 / taps), ky = int(k0 % taps) / g.kw, kx = int(k0 % taps) % g.kw;
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i lane2 = _mm512_slli_epi32(lane, 1);
  // One segment's lanes of row k into v (a register: the halves are walked in two loops, so that
  // no runtime index forces v onto the stack).
  const auto load_segment = [&](const Pre& s, int64_t chan, __m512 v) -> __m512 {
    const int y = s.y0 + ky;
    if (unsigned(y) >= unsigned(g.h)) return v;
    const float* row = s.img + chan + int64_t(y) * g.w;
    const int x0 = s.x0 + kx;  // input column of lane l0
    if (g.stride == 1) {
      const int lo = std::max(s.l0, s.l0 - x0), hi = std::min(s.l1, s.l0 - x0 + g.w);
      if (lo >= hi) return v;
      if (lo == 0 && hi == 16) return _mm512_loadu_ps(row + x0);  // the whole half, inside the row
      // Lane l reads row[x0 + l - l0]; masked-off lanes are never touched.
      return _mm512_mask_loadu_ps(v, lane_mask(lo, hi), row + (x0 - s.l0));
    }
    if (g.stride == 2 && x0 >= 0 && x0 + 2 * (s.l1 - 1 - s.l0) < g.w) {  // interior: no per-lane bounds
      const float* base = row + (x0 - 2 * s.l0);
      const __m512 lo = _mm512_maskz_loadu_ps(s.lo_m, base), hi = _mm512_maskz_loadu_ps(s.hi_m, base + 16);
      return _mm512_mask_mov_ps(v, s.lanes, _mm512_permutex2var_ps(lo, lane2, hi));
    }
    const __m512i x = _mm512_add_epi32(_mm512_set1_epi32(x0 - s.l0 * g.stride),
                                       _mm512_mullo_epi32(lane, _mm512_set1_epi32(g.stride)));
    const __mmask16 m = lane_mask(s.l0, s.l1) & _mm512_cmpge_epi32_mask(x, _mm512_setzero_si512()) &
                        _mm512_cmplt_epi32_mask(x, _mm512_set1_epi32(g.w));
    if (!m) return v;
    if (g.stride == 2) {
      // Lane l needs position 2l of the 32 floats from row + x0 - 2 l0: two masked loads of the
      // window the valid lanes span, then one two-source permute instead of a gather.
      const int first = 2 * __builtin_ctz(m), last = 2 * (31 - __builtin_clz(unsigned(m)));
      const float* base = row + (x0 - 2 * s.l0);
      const __m512 lo = first < 16 ? _mm512_maskz_loadu_ps(lane_mask(first, std::min(16, last + 1)), base)
                                   : _mm512_setzero_ps();
      const __m512 hi = last >= 16 ? _mm512_maskz_loadu_ps(lane_mask(std::max(0, first - 16), last - 15), base + 16)
                                   : _mm512_setzero_ps();
      return _mm512_mask_mov_ps(v, m, _mm512_permutex2var_ps(lo, lane2, hi));
    }
    return _mm512_mask_i32gather_ps(v, m, x, row, 4);
  };
  int nseg0 = 0;  // segments are in lane order: [0, nseg0) fill the first half
  while (nseg0 < nseg && pre[nseg0].half == 0) ++nseg0;
  for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
    const int64_t chan = int64_t(ic) * plane;
    __m512 v0 = _mm512_setzero_ps(), v1 = _mm512_setzero_ps();
    for (int i = 0; i < nseg0; ++i) v0 = load_segment(pre[i], chan, v0);
    for (int i = nseg0; i < nseg; ++i) v1 = load_segment(pre[i], chan, v1);
    _mm512_store_ps(bbuf, v0);
    _mm512_store_ps(bbuf + 16, v1);
    if (++kx == g.kw) {
      kx = 0;
      if (++ky == g.kh) ky = 0, ++ic;
    }
  }
}

using avx512_epilogue::activate;

// The whole K in one chunk, a full panel whose 16-lane halves each land on consecutive dst
// elements (halves_contiguous), and 8 real rows: the tile goes from registers to dst (bias,
// residual, activation in the epilogue's order, so the bits are the same) without the panel
// buffer. at0/at1: dst index of row oc0's lanes 0 and 16; rows are dst_ch apart.
void micro_8x32_direct(int64_t kc, const float* a, const float* b, const GemmConvGeom& g, const GemmConvArgs& ar,
                       int oc0, int64_t at0, int64_t at1) {
  // The caller sends sigmoid layers elsewhere: activate's sigmoid calls expf, and no call may
  // follow the loop (micro_8x32_then).
  const bool relu = ar.act == Activation::relu;
  avx512_micro::micro_8x32_rows(kc, a, b, [&](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    const int64_t o = int64_t(r) * g.dst_ch;
    avx512_epilogue::store_row_direct(lo, hi, ar.bias ? ar.bias[oc0 + r] : 0.f, ar.residual, ar.dst, at0 + o, at1 + o,
                                      relu);
  });
}

// micro_8x32_direct for a transposed conv's column phase (x_step 2, no residual: the phases of
// kernels/conv_transpose2d have none): each 8-lane quarter of the tile is 8 output columns two
// apart from at[q] (quarters_every_other), spread to the even elements of a 16-float window and
// stored with one masked store, as the epilogue does (same adds in the same order), without the
// panel buffer and the epilogue's per-segment walk. Measured at batch 8: D1.5 -7 to -14%, D1.3 -3
// to -12%, D1.2 (8-column phase rows) -7%.
void micro_8x32_direct_x2(int64_t kc, const float* a, const float* b, const GemmConvGeom& g, const GemmConvArgs& ar,
                          int oc0, const int64_t at[4]) {
  const bool relu = ar.act == Activation::relu;
  const __m512i spread_lo = _mm512_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7);
  const __m512i spread_hi = _mm512_setr_epi32(8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13, 14, 14, 15, 15);
  const __mmask16 even = 0x5555;
  const auto put = [&](__m512 v, int64_t at_lo, int64_t at_hi) {  // lanes 0-7 to dst[at_lo + 2 l], 8-15 at_hi
    __m512 lo = _mm512_permutexvar_ps(spread_lo, v), hi = _mm512_permutexvar_ps(spread_hi, v);
    if (relu) lo = _mm512_max_ps(lo, _mm512_setzero_ps()), hi = _mm512_max_ps(hi, _mm512_setzero_ps());
    _mm512_mask_storeu_ps(ar.dst + at_lo, even, lo);
    _mm512_mask_storeu_ps(ar.dst + at_hi, even, hi);
  };
  avx512_micro::micro_8x32_rows(kc, a, b, [&](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    const int64_t o = int64_t(r) * g.dst_ch;
    const __m512 bias = _mm512_set1_ps(ar.bias ? ar.bias[oc0 + r] : 0.f);
    put(_mm512_add_ps(lo, bias), at[0] + o, at[1] + o);
    put(_mm512_add_ps(hi, bias), at[2] + o, at[3] + o);
  });
}

// One 16-lane row of a narrow tile straight to dst (the epilogue's order: + bias, + residual,
// activation); lanes outside m (past the panel's columns) are neither read nor written.
__attribute__((always_inline)) inline void store_row16(const GemmConvArgs& ar, bool relu, __mmask16 m, int oc,
                                                       int64_t at, __m512 acc) {
  __m512 v = _mm512_add_ps(acc, _mm512_set1_ps(ar.bias ? ar.bias[oc] : 0.f));
  if (m == 0xffff) {
    if (ar.residual) v = _mm512_add_ps(v, _mm512_loadu_ps(ar.residual + at));
    if (relu) v = _mm512_max_ps(v, _mm512_setzero_ps());
    _mm512_storeu_ps(ar.dst + at, v);
    return;
  }
  if (ar.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, ar.residual + at));
  if (relu) v = _mm512_max_ps(v, _mm512_setzero_ps());
  _mm512_mask_storeu_ps(ar.dst + at, m, v);
}

// The narrow panel's counterparts of micro_8x32_direct (narrow_contiguous): one row block, or two
// (rows oc0 .. oc0 + 15), from registers to dst. at = dst index of row oc0's lane 0; m = the
// panel's columns. Measured: the epilogue through the panel buffer was 11% of E.s3.conv3 at batch 1.
// B: the packed panel (b_stride kNr), or src itself (NarrowB: narrow_src_in_place).
struct NarrowB {
  const float* b;
  int64_t stride;
  bool in_place;  // read with the column mask (src's rows may end before lane 16)
};

void micro_8x16_direct(int64_t kc, const float* a, const NarrowB& nb, const GemmConvGeom& g, const GemmConvArgs& ar,
                       int oc0, int64_t at, __mmask16 m) {
  const bool relu = ar.act == Activation::relu;
  const auto out = [&](__m512 x0, __m512 x1, __m512 x2, __m512 x3, __m512 x4, __m512 x5, __m512 x6, __m512 x7) {
#define M2D_OUT(r) store_row16(ar, relu, m, oc0 + r, at + int64_t(r) * g.dst_ch, x##r);
    M2D_ROWS8(M2D_OUT)
#undef M2D_OUT
  };
  if (nb.in_place) avx512_micro::micro_8x16_then<true>(kc, a, nb.b, nb.stride, m, nullptr, out);
  else avx512_micro::micro_8x16_then(kc, a, nb.b, nb.stride, m, nullptr, out);
}

void micro_16x16_direct(int64_t kc, const float* a0, const float* a1, const NarrowB& nb, const GemmConvGeom& g,
                        const GemmConvArgs& ar, int oc0, int64_t at, __mmask16 m) {
  const bool relu = ar.act == Activation::relu;
  const auto out = [&](__m512 x0, __m512 x1, __m512 x2, __m512 x3, __m512 x4, __m512 x5, __m512 x6,
                                     __m512 x7, __m512 y0, __m512 y1, __m512 y2, __m512 y3, __m512 y4, __m512 y5,
                                     __m512 y6, __m512 y7) {
#define M2D_OUT(r)                                                            \
  store_row16(ar, relu, m, oc0 + r, at + int64_t(r) * g.dst_ch, x##r);        \
  store_row16(ar, relu, m, oc0 + 8 + r, at + int64_t(8 + r) * g.dst_ch, y##r);
    M2D_ROWS8(M2D_OUT)
#undef M2D_OUT
  };
  if (nb.in_place) avx512_micro::micro_16x16_then<true>(kc, a0, a1, nb.b, nb.stride, m, nullptr, nullptr, out);
  else avx512_micro::micro_16x16_then(kc, a0, a1, nb.b, nb.stride, m, nullptr, nullptr, out);
}

// Bit 2 i of the result = bit i of m (i < 8): the store mask of lanes spread to even elements.
inline __mmask16 even_bits(unsigned m) {
  unsigned r = 0;
  for (int i = 0; i < 8; ++i) r |= ((m >> i) & 1u) << (2 * i);
  return __mmask16(r);
}

// Whether each 16-lane half of a full panel lands on 16 consecutive dst elements: one segment, or
// whole consecutive rows of one image (8x8 planes: 2 rows per half; 4x4: one image per half).
// Then micro_8x32_direct stores the tile from registers; at[h] = dst index of lane 16 h, channel 0.
// dst index of a segment's first lane, channel 0.
int64_t segment_dst_index(const GemmConvGeom& g, const GemmSegment& s) {
  return s.img * g.dst_img + int64_t(s.oy * g.y_step + g.y_off) * g.dst_row + int64_t(s.ox0) * g.x_step + g.x_off;
}

bool halves_contiguous(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t at[2]) {
  if (g.x_step != 1) return false;
  int i = 0;
  for (int h = 0; h < 2; ++h) {
    if (i >= nseg || segs[i].lane0 != 16 * h) return false;
    at[h] = segment_dst_index(g, segs[i]);
    for (; i < nseg && segs[i].lane0 < 16 * (h + 1); ++i)
      if (segment_dst_index(g, segs[i]) != at[h] + (segs[i].lane0 - 16 * h)) return false;
    if (segs[i - 1].lane1 != 16 * (h + 1)) return false;
  }
  return true;
}

// The x_step-2 counterpart of halves_contiguous, for a full panel: each 8-lane quarter lies in one
// segment (phase rows of 8 or more columns: D1.2 to D1.5), at[q] = dst index of lane 8 q, channel 0.
bool quarters_every_other(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t at[4]) {
  if (g.x_step != 2) return false;
  int q = 0;
  for (int i = 0; i < nseg && q < 4; ++i) {
    const GemmSegment& sg = segs[i];
    for (; q < 4 && sg.lane0 <= 8 * q && 8 * q + 8 <= sg.lane1; ++q)
      at[q] = segment_dst_index(g, sg) + int64_t(8 * q - sg.lane0) * 2;
    if (q < 4 && sg.lane1 > 8 * q) return false;  // quarter q starts inside this segment and runs past it
  }
  return q == 4;
}

// Whether a narrow panel's columns (all in the first half) land on consecutive dst elements (a 4x4
// plane at batch 1: the image's 16 pixels); then micro_8x16_direct / micro_16x16_direct store
// from registers. at = dst index of lane 0, channel 0; lanes = the panel's columns.
bool narrow_contiguous(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t* at, int* lanes) {
  if (g.x_step != 1 || nseg == 0 || segs[0].lane0 != 0 || segs[nseg - 1].lane1 > 16) return false;
  *at = segment_dst_index(g, segs[0]);
  for (int i = 1; i < nseg; ++i)
    if (segment_dst_index(g, segs[i]) != *at + segs[i].lane0) return false;
  *lanes = segs[nseg - 1].lane1;
  return true;
}

// Whether a pointwise layer's narrow panel can read B in place: its columns are consecutive pixels
// of one image, so row k of B is src[img][k][p0 .. p0 + lanes) (a 4x4 plane at batch 1: one
// 64-byte line per input channel) and pack_b has nothing to do. *offset = src index of row 0's
// lane 0. Measured: packing was 15-20% of the stage-3 1x1 layers at batch 1 (both threads of a
// row split pack the whole panel).
bool narrow_src_in_place(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t* offset) {
  const auto pos = [&](const GemmSegment& s) { return int64_t(s.oy) * g.w + s.ox0; };
  if (nseg == 0 || segs[0].lane0 != 0) return false;
  for (int i = 1; i < nseg; ++i)
    if (segs[i].img != segs[0].img || pos(segs[i]) != pos(segs[0]) + segs[i].lane0) return false;
  *offset = int64_t(segs[0].img) * g.c_in * g.h * g.w + pos(segs[0]);
  return true;
}

void epilogue(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
              int64_t block0, int64_t block1, const float* cpanel) {
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i spread_lo = _mm512_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7);
  const __m512i spread_hi = _mm512_setr_epi32(8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13, 14, 14, 15, 15);
  for (int64_t b = block0; b < block1; ++b)
    for (int r = 0; r < kGemmMr; ++r) {
      const int oc = int(b) * kGemmMr + r;
      if (oc >= g.c_out) return;
      const float* crow = cpanel + ((b - block0) * kGemmMr + r) * kGemmNr;
      const __m512 bias = _mm512_set1_ps(a.bias ? a.bias[oc] : 0.f);
      for (int i = 0; i < nseg; ++i) {
        const GemmSegment& s = segs[i];
        const int half = s.lane0 >> 4, l0 = s.lane0 & 15, l1 = s.lane1 - 16 * half;
        const __mmask16 m = lane_mask(l0, l1);
        const int64_t at = s.img * g.dst_img + oc * g.dst_ch + int64_t(s.oy * g.y_step + g.y_off) * g.dst_row +
                           int64_t(s.ox0) * g.x_step + g.x_off;  // dst index of lane l0
        __m512 v = _mm512_add_ps(_mm512_load_ps(crow + 16 * half), bias);
        if (g.x_step == 1 && m == 0xffff) {  // the whole half: plain load/store (measured faster than masked)
          if (a.residual) v = _mm512_add_ps(v, _mm512_loadu_ps(a.residual + at));
          _mm512_storeu_ps(a.dst + at, activate(v, a.act));
        } else if (g.x_step == 1) {
          if (a.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, a.residual + (at - l0)));
          _mm512_mask_storeu_ps(a.dst + (at - l0), m, activate(v, a.act));
        } else if (g.x_step == 2) {
          // Every other column (a transposed conv's column phase): lanes spread to the even
          // elements of two 16-float windows, two masked stores instead of a 16-lane scatter
          // (the scatter was 16% of D1.3 / D1.5, perf). Same adds in the same order.
          const int64_t base = at - 2 * l0;  // dst index of lane 0
          const __mmask16 mlo = even_bits(m & 0xff), mhi = even_bits(m >> 8);
          __m512 lo = _mm512_permutexvar_ps(spread_lo, v), hi = _mm512_permutexvar_ps(spread_hi, v);
          if (a.residual) {
            lo = _mm512_add_ps(lo, _mm512_maskz_loadu_ps(mlo, a.residual + base));
            hi = _mm512_add_ps(hi, _mm512_maskz_loadu_ps(mhi, a.residual + base + 16));
          }
          if (mlo) _mm512_mask_storeu_ps(a.dst + base, mlo, activate(lo, a.act));
          if (mhi) _mm512_mask_storeu_ps(a.dst + base + 16, mhi, activate(hi, a.act));
        } else {
          const __m512i idx = _mm512_mullo_epi32(_mm512_sub_epi32(lane, _mm512_set1_epi32(l0)),
                                                 _mm512_set1_epi32(g.x_step));
          if (a.residual) v = _mm512_add_ps(v, _mm512_mask_i32gather_ps(_mm512_setzero_ps(), m, idx, a.residual + at, 4));
          _mm512_mask_i32scatter_ps(a.dst + at, m, idx, activate(v, a.act), 4);
        }
      }
    }
}

// Which microkernel and store path a panel's row blocks take (gemm_conv_f32_avx512), from its
// segments: the same for every item of the panel.
struct PanelPaths {
  bool dense_1x1 = false;      // gemm_panel_is_dense
  bool narrow = false;         // only the first 16 lanes have columns
  bool direct = false;         // whole K, each 16-lane half contiguous in dst, no sigmoid: micro_8x32_direct
  bool direct_x2 = false;      // the same per 8-lane quarter for a transposed conv's column phase
  bool narrow_direct = false;  // the same for a narrow panel (narrow_contiguous)
  bool b_in_place = false;     // B read from src: every row block takes the narrow direct path (whole blocks)
  int64_t half_at[2] = {0, 0};          // dst index of lanes 0 and 16 (channel 0)
  int64_t quarter_at[4] = {0, 0, 0, 0}; // dst index of lanes 0, 8, 16, 24
  int64_t narrow_at = 0;                // dst index of lane 0
  int narrow_lanes = 0;
  NarrowB narrow_b{nullptr, kGemmNr, false};
};

PanelPaths panel_paths(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg, int64_t col0,
                       bool pointwise, const float* bbuf) {
  PanelPaths r;
  const int64_t k_total = g.k();
  const bool whole_k = k_total > 0 && k_total <= kGemmKc && a.act != Activation::sigmoid;
  r.dense_1x1 = gemm_panel_is_dense(g, col0);
  r.narrow = g.cols() - col0 <= kGemmNr / 2;
  r.direct = whole_k && halves_contiguous(g, segs, nseg, r.half_at);
  r.direct_x2 = !r.direct && whole_k && !a.residual && quarters_every_other(g, segs, nseg, r.quarter_at);
  r.narrow_direct = r.narrow && whole_k && narrow_contiguous(g, segs, nseg, &r.narrow_at, &r.narrow_lanes);
  int64_t src_at = 0;
  r.b_in_place = r.narrow_direct && pointwise && g.c_out % kGemmMr == 0 && narrow_src_in_place(g, segs, nseg, &src_at);
  r.narrow_b = r.b_in_place ? NarrowB{a.src + src_at, int64_t(g.h) * g.w, true} : NarrowB{bbuf, kGemmNr, false};
  return r;
}

}  // namespace

void gemm_pack_b_f32_avx512(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg,
                            bool dense_1x1, int64_t k0, int64_t k1, float* bbuf) {
  pack_b(g, src, segs, nseg, dense_1x1, k0, k1, bbuf);
}

void gemm_epilogue_f32_avx512(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
                              int64_t block0, int64_t block1, const float* cpanel) {
  epilogue(g, a, segs, nseg, block0, block1, cpanel);
}

bool gemm_halves_contiguous_avx512(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t at[2]) {
  return halves_contiguous(g, segs, nseg, at);
}

void gemm_conv_f32_avx512(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch) {
  const GemmWork work = gemm_work(g, t.count);
  if (work.items() <= 0) return;
  const int64_t k_total = g.k();
  float* bbuf = scratch;                       // [kGemmKc][32]
  float* cpanel = scratch + std::min<int64_t>(std::max<int64_t>(k_total, 1), kGemmKc) * kGemmNr;  // after B (gemm_scratch_floats)
  const bool pointwise = g.kh == 1 && g.kw == 1 && g.stride == 1 && g.pad_y == 0 && g.pad_x == 0 &&
                         g.out_h == g.h && g.out_w == g.w;
  // The B chunk after the current one (next K chunk of this panel, or the next panel's first)
  // is prefetched a slice per row block, so the multiply hides the strided src reads; each row
  // block's epilogue runs as soon as its last chunk is done (docs/decisions/002-conv-engine.md).
  // Items (kernels/work_claims.h): "next" is this thread's likely next item; a stolen item finds
  // nothing prefetched for it, and a panel's B, packed once (whole K), serves all of its items.
  GemmSegment seg_buf[2][kGemmNr];
  GemmSegment* segs = seg_buf[0];
  GemmSegment* next_segs = seg_buf[1];
  int64_t seg_panel = -1;     // the panel segs describes
  int64_t packed_panel = -1;  // the panel whose whole-K B chunk is in bbuf
  int nseg = 0;
  // Only where it measured a gain: strided layers (each panel's src rows are new and 4 KiB
  // apart) and 1x1 layers on planes of >= 256 pixels. Stride-1 kxk layers re-read most rows from
  // the previous panel, and the small-plane 1x1 layers (src <= 2 MiB, in L2) lost 5-15% with it.
  const bool prefetch = g.stride > 1 || (g.kh * g.kw == 1 && int64_t(g.h) * g.w >= 256);
  // One panel (batch-1 4x4 layers): tiny outputs, streamed weights; the owner's last item may go too.
  ClaimIterator items(t, work.items(), work.panels > 1 ? 1 : 0);
  PanelPaths paths;
  int64_t paths_panel = -1;  // the panel paths describes
  int64_t item = 0;
  while (items.next(&item)) {
    const int64_t p = work.panel(item);
    const IndexRange rows = work.rows(item);
    if (seg_panel != p) nseg = gemm_panel_segments(g, p * kGemmNr, segs), seg_panel = p;
    // How this panel's blocks are computed and stored: the same for all of its items, so worked
    // out once per panel rather than per item (a one-panel layer's items are two row blocks).
    if (paths_panel != p) paths = panel_paths(g, a, segs, nseg, p * kGemmNr, pointwise, bbuf), paths_panel = p;
    const bool dense_1x1 = paths.dense_1x1, narrow = paths.narrow, direct = paths.direct;
    const bool direct_x2 = paths.direct_x2, narrow_direct = paths.narrow_direct, b_in_place = paths.b_in_place;
    const int64_t* half_at = paths.half_at;
    const int64_t* quarter_at = paths.quarter_at;
    const int64_t narrow_at = paths.narrow_at;
    const int narrow_lanes = paths.narrow_lanes;
    const NarrowB narrow_b = paths.narrow_b;
    const GemmNext next = gemm_next(g, work, items.likely_next(item), p, next_segs);
    const bool has_next_panel = next.new_panel;
    const int64_t nblocks = rows.size();
    if (k_total == 0)  // a transposed-conv phase no tap reaches: bias only
      std::fill(cpanel, cpanel + nblocks * kGemmMr * kGemmNr, 0.f);
    for (int64_t k0 = 0; k0 < k_total; k0 += kGemmKc) {
      const int64_t kc = std::min<int64_t>(kGemmKc, k_total - k0);
      const bool last_chunk = k0 + kc >= k_total;
      // What to prefetch: rows [nk0, nk1) of panel (pseg, pn, pdense).
      const GemmSegment* pseg = last_chunk ? next_segs : segs;
      const int pn = last_chunk ? next.nseg : nseg;
      const bool pdense = last_chunk ? next.dense : dense_1x1;
      const int64_t nk0 = last_chunk ? 0 : k0 + kc;
      const int64_t nk1 = last_chunk ? (has_next_panel ? std::min<int64_t>(kGemmKc, k_total) : 0)
                                     : std::min<int64_t>(k0 + 2 * kGemmKc, k_total);
      const bool b_ready = k0 == 0 && kc == k_total && packed_panel == p;  // whole K, packed by an earlier item
      if (!b_in_place && !b_ready) pack_b(g, a.src, segs, nseg, dense_1x1, k0, k0 + kc, bbuf);
      packed_panel = kc == k_total && !b_in_place ? p : -1;
      const int64_t step = narrow && avx512_micro::narrow_pairs(kc) ? 2 : 1;  // row blocks per microkernel call
      for (int64_t b = rows.begin; b < rows.end; b += step) {
        const int64_t i = b - rows.begin;
        const float* ab = a.packed + (b * k_total + k0) * kGemmMr;
        // The next row block's residual, one block ahead of its epilogue, where the tile is stored
        // from registers: each half of a row is one 64-byte line, 16 prefetches. The general walk
        // over the panel's segments (gemm_prefetch_residual), for every path and for the next
        // item's first block too, cost more than it saved once the activations stayed in L2:
        // without it E+P was 1-2% faster at batch 1 and 8, with this one 2-3% (the stage-0 conv3
        // layers -15%; docs/decisions/002-conv-engine.md).
        if (direct && last_chunk && a.residual && b + 1 < rows.end) {
          const int64_t next_ch = (b + 1) * kGemmMr * g.dst_ch;
          for (int r = 0; r < kGemmMr; ++r) {
            _mm_prefetch(reinterpret_cast<const char*>(a.residual + half_at[0] + next_ch + r * g.dst_ch), _MM_HINT_T0);
            _mm_prefetch(reinterpret_cast<const char*>(a.residual + half_at[1] + next_ch + r * g.dst_ch), _MM_HINT_T0);
          }
        }
        float* cb = cpanel + i * kGemmMr * kGemmNr;
        const int64_t blocks_here = std::min(step, rows.end - b);  // this call's row blocks
        if (direct && (b + 1) * kGemmMr <= g.c_out) {
          const int64_t ch = b * kGemmMr * g.dst_ch;
          micro_8x32_direct(kc, ab, bbuf, g, a, int(b) * kGemmMr, half_at[0] + ch, half_at[1] + ch);  // no panel buffer
        } else if (direct_x2 && (b + 1) * kGemmMr <= g.c_out) {
          const int64_t ch = b * kGemmMr * g.dst_ch;
          const int64_t at[4] = {quarter_at[0] + ch, quarter_at[1] + ch, quarter_at[2] + ch, quarter_at[3] + ch};
          micro_8x32_direct_x2(kc, ab, bbuf, g, a, int(b) * kGemmMr, at);
        } else if (narrow_direct && (b + blocks_here) * kGemmMr <= g.c_out) {
          const int64_t at = narrow_at + b * kGemmMr * g.dst_ch;
          const __mmask16 m = lane_mask(0, narrow_lanes);
          if (blocks_here == 2) micro_16x16_direct(kc, ab, ab + k_total * kGemmMr, narrow_b, g, a, int(b) * kGemmMr, at, m);
          else micro_8x16_direct(kc, ab, narrow_b, g, a, int(b) * kGemmMr, at, m);
        } else {
          if (!narrow) micro_8x32(kc, ab, bbuf, cb, k0 == 0);
          else if (blocks_here == 2)
            micro_16x16(kc, ab, ab + k_total * kGemmMr, bbuf, cb, cb + kGemmMr * kGemmNr, k0 == 0);
          else micro_8x16(kc, ab, bbuf, cb, k0 == 0);
          // The last chunk finishes these blocks: their epilogue runs now, while the tile is in L1,
          // and its dst stores overlap the next block's multiply-adds.
          if (last_chunk) epilogue(g, a, segs, nseg, b, b + blocks_here, cb);
        }
        if (prefetch && nk1 > nk0 && i % 4 == 0)  // slices of 4 blocks: fewer calls (i is even when step is 2)
          gemm_prefetch_b(g, a.src, pseg, pn, pdense, nk0 + (nk1 - nk0) * i / nblocks,
                          nk0 + (nk1 - nk0) * std::min<int64_t>(i + 4, nblocks) / nblocks);
      }
    }
    if (k_total == 0) epilogue(g, a, segs, nseg, rows.begin, rows.end, cpanel);
    if (has_next_panel) std::swap(segs, next_segs), nseg = next.nseg, seg_panel = next.panel;
  }
}

}  // namespace m2d

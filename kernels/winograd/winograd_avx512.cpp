// Winograd engines, AVX-512: F(2x2, 3x3) and F(4x4, 3x3) (winograd.h) and F(3x3, 2x2) of the
// stride-2 transposed convolutions (winograd_deconv.h), one panel loop (run_engine) for all
// three. Per 32-tile panel: the input transform of every channel into V [xi][c_in][32] (the 16
// tiles of a half are 16 lanes: each patch row is three masked loads and two permutes for 2x2
// tiles, five loads and eight permutes for 4x4, four loads and eight permutes for the 4x4
// patches 3 pixels apart), then per block of 8 output channels (GEMM rows) the 16 or 36 GEMMs
// (avx512_micro::micro_8x32 over K = c_in; two blocks x 16 lanes on a narrow panel) into M
// [xi][8][32], and the output transform with bias, residual and activation straight into dst.
// Checked against the scalar twins and the direct references (tests/kernels/test_conv2d.cpp,
// test_conv_transpose.cpp).
#include <immintrin.h>

// gcc 12's intrinsics pass _mm512_undefined_ps() as the unused source of masked builtins
// (_mm512_max_ps, _mm512_alignr_epi32), which -Wmaybe-uninitialized then reports in every
// caller: a known false positive of that header, silenced for this file only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>
#include <cmath>

#include "kernels/activation_avx512.h"
#include "kernels/conv2d/gemm_micro_avx512.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/winograd/winograd.h"
#include "kernels/winograd/winograd_deconv.h"
#include "kernels/winograd/winograd_tiles.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

constexpr int64_t kWinogradPrefetchPlane = 64 * 64;  // input plane (pixels) from which the next panel is prefetched

inline __mmask16 bits_in(int lo, int hi) {  // bits [lo, hi) of 16, clipped; empty when hi <= lo
  lo = std::max(lo, 0);
  hi = std::min(hi, 16);
  if (hi <= lo) return 0;
  return __mmask16(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

inline __m512 shift_in(__m512 v, __m512 next) {  // lanes 1..15 of v, then lane 0 of next
  return _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(next), _mm512_castps_si512(v), 1));
}

// One segment of tiles (consecutive tx in one tile row, inside one 16-lane half), hoisted.
struct InSeg {
  const float* img;  // src channel 0 of the segment's image
  int y0;            // input row of patch row 0
  int xs;            // window start: lane l's patch column c is xs + Tile l + c
  __mmask16 m[5];    // window elements [16 k, 16 k + 16) inside the image's columns
  __mmask16 lanes;
  bool whole;  // the segment fills its half
};

// Patches of Patch x Patch input pixels every Step pixels (Step 2, 4: the output tile; 3: the
// transposed convolutions' 4x4 patches per 6x6 output block), from row / column -1: a window of
// 16 Step + Patch - Step columns, 34 (3 masks), 66 (5) or 49 (4).
template <int Step, int Patch>
InSeg in_seg(const Conv2dShape& s, const float* src, const GemmSegment& g) {
  const int l0 = g.lane0 & 15, len = g.lane1 - g.lane0;
  InSeg r;
  r.img = src + int64_t(g.img) * s.c_in * s.h * s.w;
  r.y0 = Step * g.oy - 1;
  r.xs = Step * (g.ox0 - l0) - 1;
  const int j0 = std::max(0, Step * g.ox0 - 1) - r.xs;
  const int j1 = std::min(s.w, Step * (g.ox0 + len) + Patch - Step - 1) - r.xs;
  for (int k = 0; k < 5; ++k) r.m[k] = bits_in(j0 - 16 * k, j1 - 16 * k);
  r.lanes = bits_in(l0, l0 + len);
  r.whole = len == 16;
  return r;
}

// V of every channel for the panel's 4x4 patches, Step 2 (F(2x2, 3x3)) or 3 (winograd_deconv.h)
// pixels apart: vbuf [16][c_in][32]. Step 2: patch columns 0, 1 are the window's even and odd
// elements, 2, 3 those one lane on. Step 3: column c of lane l is element 3 l + c, picked from
// (w0, w1) below element 32 and from (w2, w3) with the same index from there on.
template <int Step>
void input_transform(const Conv2dShape& s, const InSeg* segs, int nseg, int nseg0, float* vbuf) {
  static_assert(Step == 2 || Step == 3, "4x4 patches every 2 or 3 pixels");
  const int64_t plane = int64_t(s.h) * s.w, xi_stride = winograd_v_stride(s.c_in);
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  __m512i third[4] = {};  // Step 3: (3 l + c) mod 32, and the lanes where 3 l + c >= 32
  __mmask16 upper[4] = {};
  if constexpr (Step == 3)
    for (int c = 0; c < 4; ++c) {
      alignas(64) int32_t idx[16];
      for (int l = 0; l < 16; ++l) {
        idx[l] = (3 * l + c) & 31;
        if (3 * l + c >= 32) upper[c] = __mmask16(upper[c] | (1u << l));
      }
      third[c] = _mm512_load_si512(idx);
    }
  for (int ic = 0; ic < s.c_in; ++ic) {
    const int64_t chan = int64_t(ic) * plane;
    for (int half = 0; half < 2; ++half) {
      const int i0 = half == 0 ? 0 : nseg0, i1 = half == 0 ? nseg0 : nseg;
      // No tiles in this half: the panel is narrow (<= 16 tiles), and its GEMMs (micro_16x16 /
      // micro_8x16) read lanes 0-15 only, so the half is left as it is.
      if (i0 == i1) continue;
      __m512 d[4][4];
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) d[r][c] = _mm512_setzero_ps();
      for (int i = i0; i < i1; ++i) {
        const InSeg& g = segs[i];
        for (int r = 0; r < 4; ++r) {
          const int y = g.y0 + r;
          if (unsigned(y) >= unsigned(s.h)) continue;  // padding row: zeros
          // Masked-off lanes are never read (the window may start before the row).
          const float* row = g.img + chan + int64_t(y) * s.w + g.xs;
          const __m512 w0 = _mm512_maskz_loadu_ps(g.m[0], row), w1 = _mm512_maskz_loadu_ps(g.m[1], row + 16);
          const __m512 w2 = _mm512_maskz_loadu_ps(g.m[2], row + 32);
          __m512 c0, c1, c2, c3;
          if constexpr (Step == 2) {
            c0 = _mm512_permutex2var_ps(w0, even, w1), c1 = _mm512_permutex2var_ps(w0, odd, w1);
            c2 = shift_in(c0, w2), c3 = shift_in(c1, shift_in(w2, w2));
          } else {
            const __m512 w3 = _mm512_maskz_loadu_ps(g.m[3], row + 48);
            __m512 c[4];
            for (int k = 0; k < 4; ++k)
              c[k] = _mm512_mask_blend_ps(upper[k], _mm512_permutex2var_ps(w0, third[k], w1),
                                          _mm512_permutex2var_ps(w2, third[k], w3));
            c0 = c[0], c1 = c[1], c2 = c[2], c3 = c[3];
          }
          if (g.whole) {
            d[r][0] = c0, d[r][1] = c1, d[r][2] = c2, d[r][3] = c3;
          } else {
            d[r][0] = _mm512_mask_mov_ps(d[r][0], g.lanes, c0);
            d[r][1] = _mm512_mask_mov_ps(d[r][1], g.lanes, c1);
            d[r][2] = _mm512_mask_mov_ps(d[r][2], g.lanes, c2);
            d[r][3] = _mm512_mask_mov_ps(d[r][3], g.lanes, c3);
          }
        }
      }
      // The scalar twin's order (winograd_input_tile): t = d B, then V = B^T t.
      __m512 t[4][4];
      for (int r = 0; r < 4; ++r) {
        t[r][0] = _mm512_sub_ps(d[r][0], d[r][2]);
        t[r][1] = _mm512_add_ps(d[r][1], d[r][2]);
        t[r][2] = _mm512_sub_ps(d[r][2], d[r][1]);
        t[r][3] = _mm512_sub_ps(d[r][1], d[r][3]);
      }
      float* out = vbuf + ic * kGemmNr + 16 * half;
      for (int j = 0; j < 4; ++j) {
        _mm512_store_ps(out + (0 + j) * xi_stride, _mm512_sub_ps(t[0][j], t[2][j]));
        _mm512_store_ps(out + (4 + j) * xi_stride, _mm512_add_ps(t[1][j], t[2][j]));
        _mm512_store_ps(out + (8 + j) * xi_stride, _mm512_sub_ps(t[2][j], t[1][j]));
        _mm512_store_ps(out + (12 + j) * xi_stride, _mm512_sub_ps(t[1][j], t[3][j]));
      }
    }
  }
}

using avx512_epilogue::activate;

// The first segment in 16-lane half `half` (segments come in lane order), nseg when it has none.
inline int first_in_half(const GemmSegment* segs, int nseg, int half) {
  int i = 0;
  while (i < nseg && (segs[i].lane0 >> 4) < half) ++i;
  return i < nseg && (segs[i].lane0 >> 4) == half ? i : nseg;
}

// Calls f(oc, bias, half, i0, m) for each of row block b's 8 channels (up to c_out) and each
// 16-lane half with segments: i0 = the half's first segment, m = that channel's lanes of M.
// Both inline into the output transforms (a call would pass bias and spill per channel).
template <class F>
__attribute__((always_inline)) inline void for_each_channel_half(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                                  const float* mbuf, F&& f) {
  for (int r8 = 0; r8 < kGemmMr; ++r8) {
    const int oc = int(b) * kGemmMr + r8;
    if (oc >= s.c_out) return;
    const __m512 bias = _mm512_set1_ps(a.bias ? a.bias[oc] : 0.f);
    for (int half = 0; half < 2; ++half) {
      const int i0 = first_in_half(segs, nseg, half);
      if (i0 != nseg) f(oc, bias, half, i0, mbuf + r8 * kGemmNr + 16 * half);
    }
  }
}

// Y = A^T M A for the 8 channels of row block b, + bias, + residual, activation, into dst.
void output_transform(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                      const float* mbuf) {
  const int64_t plane = int64_t(s.h) * s.w;
  const __m512i ilv_lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
  const __m512i ilv_hi = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
  for_each_channel_half(s, a, segs, nseg, b, mbuf, [&](int oc, __m512 bias, int half, int i0, const float* m) __attribute__((always_inline)) {
    __m512 s0[4], s1[4];  // the scalar twin's order (winograd_output_tile)
    for (int j = 0; j < 4; ++j) {
      const __m512 m0 = _mm512_load_ps(m + (0 + j) * kGemmMr * kGemmNr), m1 = _mm512_load_ps(m + (4 + j) * kGemmMr * kGemmNr);
      const __m512 m2 = _mm512_load_ps(m + (8 + j) * kGemmMr * kGemmNr), m3 = _mm512_load_ps(m + (12 + j) * kGemmMr * kGemmNr);
      s0[j] = _mm512_add_ps(_mm512_add_ps(m0, m1), m2);
      s1[j] = _mm512_sub_ps(_mm512_sub_ps(m1, m2), m3);
    }
    __m512 y[2][2];
    y[0][0] = _mm512_add_ps(_mm512_add_ps(s0[0], s0[1]), s0[2]);
    y[0][1] = _mm512_sub_ps(_mm512_sub_ps(s0[1], s0[2]), s0[3]);
    y[1][0] = _mm512_add_ps(_mm512_add_ps(s1[0], s1[1]), s1[2]);
    y[1][1] = _mm512_sub_ps(_mm512_sub_ps(s1[1], s1[2]), s1[3]);
    for (int dy = 0; dy < 2; ++dy) {
      const __m512 ya = _mm512_add_ps(y[dy][0], bias), yb = _mm512_add_ps(y[dy][1], bias);
      // Element e of (lo, hi) is output column xs + e of the segment's row (lane e / 2, dx e % 2).
      const __m512 lo = _mm512_permutex2var_ps(ya, ilv_lo, yb), hi = _mm512_permutex2var_ps(ya, ilv_hi, yb);
      for (int i = i0; i < nseg && (segs[i].lane0 >> 4) == half; ++i) {
        const GemmSegment& g = segs[i];
        const int l0 = g.lane0 & 15, len = g.lane1 - g.lane0;
        const int64_t at = (int64_t(g.img) * s.c_out + oc) * plane + int64_t(2 * g.oy + dy) * s.w + 2 * (g.ox0 - l0);
        __m512 vlo = lo, vhi = hi;
        if (len == 16) {
          if (a.residual) {
            vlo = _mm512_add_ps(vlo, _mm512_loadu_ps(a.residual + at));
            vhi = _mm512_add_ps(vhi, _mm512_loadu_ps(a.residual + at + 16));
          }
          _mm512_storeu_ps(a.dst + at, activate(vlo, a.act));
          _mm512_storeu_ps(a.dst + at + 16, activate(vhi, a.act));
          continue;
        }
        const __mmask16 mlo = bits_in(2 * l0, 2 * (l0 + len)), mhi = bits_in(2 * l0 - 16, 2 * (l0 + len) - 16);
        if (a.residual) {
          vlo = _mm512_add_ps(vlo, _mm512_maskz_loadu_ps(mlo, a.residual + at));
          vhi = _mm512_add_ps(vhi, _mm512_maskz_loadu_ps(mhi, a.residual + at + 16));
        }
        _mm512_mask_storeu_ps(a.dst + at, mlo, activate(vlo, a.act));
        _mm512_mask_storeu_ps(a.dst + at + 16, mhi, activate(vhi, a.act));
      }
    }
  });
}

// ---- F(4x4, 3x3) ----

// B^T on six vectors, the scalar twin's grouping (winograd43_bt) with fused multiply-adds.
inline void bt6(const __m512 x[6], __m512 t[6]) {
  const __m512 d31 = _mm512_sub_ps(x[3], x[1]), e42 = _mm512_sub_ps(x[4], x[2]);
  const __m512 m2 = _mm512_set1_ps(-2.f), h = _mm512_set1_ps(0.5f), m25 = _mm512_set1_ps(-2.5f);
  const __m512 p15 = _mm512_set1_ps(1.5f);
  t[0] = _mm512_fmadd_ps(p15, d31, _mm512_fmadd_ps(m2, x[2], _mm512_add_ps(x[0], x[4])));
  t[1] = _mm512_fmadd_ps(_mm512_set1_ps(2.5f), x[3], _mm512_fmadd_ps(h, x[2], _mm512_sub_ps(x[4], x[1])));
  t[2] = _mm512_fmadd_ps(h, x[3], _mm512_fmadd_ps(m25, x[2], _mm512_add_ps(x[4], x[1])));
  t[3] = _mm512_fmadd_ps(_mm512_set1_ps(2.f), d31, e42);
  t[4] = _mm512_fmadd_ps(_mm512_set1_ps(-0.5f), d31, e42);
  t[5] = _mm512_fmadd_ps(p15, e42, _mm512_fmadd_ps(m2, x[3], _mm512_add_ps(x[1], x[5])));
}

// A^T on six vectors (winograd43_at), fused.
inline void at6(const __m512 x[6], __m512 y[4]) {
  const __m512 p12 = _mm512_add_ps(x[1], x[2]), m12 = _mm512_sub_ps(x[1], x[2]);
  y[0] = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(x[0], p12), x[3]), x[4]);
  y[1] = _mm512_fmadd_ps(_mm512_set1_ps(-2.f), x[4], _mm512_fmadd_ps(_mm512_set1_ps(0.5f), x[3], m12));
  y[2] = _mm512_fmadd_ps(_mm512_set1_ps(4.f), x[4], _mm512_fmadd_ps(_mm512_set1_ps(0.25f), x[3], p12));
  y[3] = _mm512_fmadd_ps(_mm512_set1_ps(-8.f), x[4], _mm512_fmadd_ps(_mm512_set1_ps(0.125f), x[3], _mm512_add_ps(m12, x[5])));
}

// V of every channel for the panel's 4x4 tiles: vbuf [36][c_in][32]. Lane l of a half is the
// tile whose patch column c is window element 4 l + c: c = 0..3 come from the first 64 elements
// (two permutes per 8 lanes), c = 4, 5 are c = 0, 1 one lane on (with elements 64, 65).
void input_transform43(const Conv2dShape& s, const InSeg* segs, int nseg, int nseg0, float* vbuf) {
  const int64_t plane = int64_t(s.h) * s.w, xi_stride = winograd_v_stride(s.c_in);
  __m512i pick[4];  // lanes 0-7: elements c + 4 l of (w0, w1); lanes 8-15: of (w2, w3)
  for (int c = 0; c < 4; ++c)
    pick[c] = _mm512_setr_epi32(c, c + 4, c + 8, c + 12, c + 16, c + 20, c + 24, c + 28, c, c + 4, c + 8, c + 12, c + 16,
                                c + 20, c + 24, c + 28);
  alignas(64) float tbuf[6][6][16];  // t = B^T applied along each patch row
  for (int ic = 0; ic < s.c_in; ++ic) {
    const int64_t chan = int64_t(ic) * plane;
    for (int half = 0; half < 2; ++half) {
      const int i0 = half == 0 ? 0 : nseg0, i1 = half == 0 ? nseg0 : nseg;
      if (i0 == i1) continue;  // a narrow panel's empty half (its GEMMs read lanes 0-15 only)
      for (int r = 0; r < 6; ++r) {
        __m512 d[6];
        for (int c = 0; c < 6; ++c) d[c] = _mm512_setzero_ps();
        for (int i = i0; i < i1; ++i) {
          const InSeg& g = segs[i];
          const int y = g.y0 + r;
          if (unsigned(y) >= unsigned(s.h)) continue;  // padding row: zeros
          const float* row = g.img + chan + int64_t(y) * s.w + g.xs;  // masked-off lanes are never read
          const __m512 w0 = _mm512_maskz_loadu_ps(g.m[0], row), w1 = _mm512_maskz_loadu_ps(g.m[1], row + 16);
          const __m512 w2 = _mm512_maskz_loadu_ps(g.m[2], row + 32), w3 = _mm512_maskz_loadu_ps(g.m[3], row + 48);
          const __m512 w4 = _mm512_maskz_loadu_ps(g.m[4], row + 64);
          __m512 c[6];
          for (int k = 0; k < 4; ++k)
            c[k] = _mm512_mask_blend_ps(0xff00, _mm512_permutex2var_ps(w0, pick[k], w1), _mm512_permutex2var_ps(w2, pick[k], w3));
          c[4] = shift_in(c[0], w4);
          c[5] = shift_in(c[1], shift_in(w4, w4));
          for (int k = 0; k < 6; ++k) d[k] = g.whole ? c[k] : _mm512_mask_mov_ps(d[k], g.lanes, c[k]);
        }
        __m512 t[6];
        bt6(d, t);
        for (int j = 0; j < 6; ++j) _mm512_store_ps(tbuf[r][j], t[j]);
      }
      float* out = vbuf + ic * kGemmNr + 16 * half;
      for (int j = 0; j < 6; ++j) {
        __m512 col[6], v[6];
        for (int r = 0; r < 6; ++r) col[r] = _mm512_load_ps(tbuf[r][j]);
        bt6(col, v);
        for (int i = 0; i < 6; ++i) _mm512_store_ps(out + (6 * i + j) * xi_stride, v[i]);
      }
    }
  }
}

// Y = A^T M A for the 8 channels of row block b, + bias, + residual, activation, into dst. Per
// output row of a tile row, the four 16-lane results (dx = 0..3) interleave into 64 consecutive
// output columns (element 4 l + dx), stored per segment with its lanes' elements masked.
void output_transform43(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                        const float* mbuf) {
  const int64_t plane = int64_t(s.h) * s.w;
  const __m512i ilv_lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
  const __m512i ilv_hi = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
  const __m512i pairs_lo = _mm512_setr_epi64(0, 8, 1, 9, 2, 10, 3, 11), pairs_hi = _mm512_setr_epi64(4, 12, 5, 13, 6, 14, 7, 15);
  constexpr int64_t xi_floats = kGemmMr * kGemmNr;
  for_each_channel_half(s, a, segs, nseg, b, mbuf, [&](int oc, __m512 bias, int half, int i0, const float* m) __attribute__((always_inline)) {
    __m512 sm[4][6];  // A^T M, column by column (the scalar twin's order)
    for (int j = 0; j < 6; ++j) {
      __m512 col[6], sj[4];
      for (int i = 0; i < 6; ++i) col[i] = _mm512_load_ps(m + (6 * i + j) * xi_floats);
      at6(col, sj);
      for (int i = 0; i < 4; ++i) sm[i][j] = sj[i];
    }
    for (int dy = 0; dy < 4; ++dy) {
      __m512 y[4];
      at6(sm[dy], y);
      for (int dx = 0; dx < 4; ++dx) y[dx] = _mm512_add_ps(y[dx], bias);
      // (y0, y1) and (y2, y3) interleaved by element, then the two by element pair: out[q]
      // holds elements 16 q .. 16 q + 15 (lanes 4 q .. 4 q + 3, dx 0..3 each).
      const __m512d a01 = _mm512_castps_pd(_mm512_permutex2var_ps(y[0], ilv_lo, y[1]));
      const __m512d b01 = _mm512_castps_pd(_mm512_permutex2var_ps(y[0], ilv_hi, y[1]));
      const __m512d a23 = _mm512_castps_pd(_mm512_permutex2var_ps(y[2], ilv_lo, y[3]));
      const __m512d b23 = _mm512_castps_pd(_mm512_permutex2var_ps(y[2], ilv_hi, y[3]));
      const __m512 out[4] = {_mm512_castpd_ps(_mm512_permutex2var_pd(a01, pairs_lo, a23)),
                             _mm512_castpd_ps(_mm512_permutex2var_pd(a01, pairs_hi, a23)),
                             _mm512_castpd_ps(_mm512_permutex2var_pd(b01, pairs_lo, b23)),
                             _mm512_castpd_ps(_mm512_permutex2var_pd(b01, pairs_hi, b23))};
      for (int i = i0; i < nseg && (segs[i].lane0 >> 4) == half; ++i) {
        const GemmSegment& g = segs[i];
        const int l0 = g.lane0 & 15, len = g.lane1 - g.lane0;
        // dst index of element 0 (lane 0, dx 0) of this segment's output row
        const int64_t at = (int64_t(g.img) * s.c_out + oc) * plane + int64_t(4 * g.oy + dy) * s.w + 4 * (g.ox0 - l0);
        for (int q = 0; q < 4; ++q) {
          const __mmask16 mq = bits_in(4 * l0 - 16 * q, 4 * (l0 + len) - 16 * q);
          if (!mq) continue;
          __m512 v = out[q];
          if (a.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(mq, a.residual + at + 16 * q));
          _mm512_mask_storeu_ps(a.dst + at + 16 * q, mq, activate(v, a.act));
        }
      }
    }
  });
}

// ---- F(3x3, 2x2) of the stride-2 transposed convolutions (winograd_deconv.h) ----

// A^T on four vectors (winograd32_at).
inline void at4(const __m512 x[4], __m512 y[3]) {
  const __m512 p12 = _mm512_add_ps(x[1], x[2]);
  y[0] = _mm512_add_ps(_mm512_add_ps(x[0], x[1]), x[2]);
  y[1] = _mm512_sub_ps(x[1], x[2]);
  y[2] = _mm512_add_ps(p12, x[3]);
}

// The 16 tiles of a half make 96 consecutive outputs of a block row, element 6 l + e being lane
// l of column vector e. Output vector q (elements 16 q .. 16 q + 15) takes each element from the
// pair (e0, e1), (e2, e3) or (e4, e5) that holds it, with one index (l + 16 (e & 1)) for all
// three pairs, then blends them by e / 2.
struct Interleave6 {
  __m512i index[6];
  __mmask16 pair1[6], pair2[6];
  Interleave6() {
    for (int q = 0; q < 6; ++q) {
      alignas(64) int32_t idx[16];
      pair1[q] = pair2[q] = 0;
      for (int i = 0; i < 16; ++i) {
        const int k = 16 * q + i, l = k / 6, e = k % 6;
        idx[i] = l + 16 * (e & 1);
        if (e / 2 == 1) pair1[q] = __mmask16(pair1[q] | (1u << i));
        if (e / 2 == 2) pair2[q] = __mmask16(pair2[q] | (1u << i));
      }
      index[q] = _mm512_load_si512(idx);
    }
  }
};

// Y = A^T M A of the 4 phases of row block b's 2 output channels (rows 4 c + phase of M), +
// bias, activation, into dst. s is the input side (Conv2dShape{n, c_in, h, w, c_out, ...}), the
// output plane 2h x 2w. Per block row e (output row 6 ty - 1 + e) the six column vectors of the
// phases interleave into 96 consecutive outputs, stored per segment with its columns masked
// (the grid's cropped column -1 and those past 2 w included).
void output_transform_deconv(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                             const float* mbuf) {
  const int oh = 2 * s.h, ow = 2 * s.w;
  const int64_t plane = int64_t(oh) * ow;
  constexpr int64_t xi_floats = kGemmMr * kGemmNr;
  const Interleave6 ilv;
  for (int c2 = 0; c2 < 2; ++c2) {
    const int oc = 2 * int(b) + c2;
    if (oc >= s.c_out) return;
    const __m512 bias = _mm512_set1_ps(a.bias ? a.bias[oc] : 0.f);
    for (int half = 0; half < 2; ++half) {
      const int i0 = first_in_half(segs, nseg, half);
      if (i0 == nseg) continue;
      __m512 y[4][3][3];  // [phase][jy][jx], the scalar twin's order (winograd32_output_tile)
      for (int ph = 0; ph < 4; ++ph) {
        const float* m = mbuf + (4 * c2 + ph) * kGemmNr + 16 * half;
        __m512 sm[3][4];
        for (int j = 0; j < 4; ++j) {
          __m512 col[4], sj[3];
          for (int i = 0; i < 4; ++i) col[i] = _mm512_load_ps(m + (4 * i + j) * xi_floats);
          at4(col, sj);
          for (int i = 0; i < 3; ++i) sm[i][j] = sj[i];
        }
        for (int i = 0; i < 3; ++i) at4(sm[i], y[ph][i]);
      }
      for (int e = 0; e < 6; ++e) {
        // Block row e is phase row parity 1 - e % 2, its row e / 2; the same for columns.
        const int py = 1 - (e & 1), jy = e >> 1;
        __m512 col[6];
        for (int ex = 0; ex < 6; ++ex) col[ex] = _mm512_add_ps(y[2 * py + 1 - (ex & 1)][jy][ex >> 1], bias);
        __m512 out[6];
        for (int q = 0; q < 6; ++q) {
          const __m512 p0 = _mm512_permutex2var_ps(col[0], ilv.index[q], col[1]);
          const __m512 p1 = _mm512_permutex2var_ps(col[2], ilv.index[q], col[3]);
          const __m512 p2 = _mm512_permutex2var_ps(col[4], ilv.index[q], col[5]);
          out[q] = activate(_mm512_mask_blend_ps(ilv.pair2[q], _mm512_mask_blend_ps(ilv.pair1[q], p0, p1), p2), a.act);
        }
        for (int i = i0; i < nseg && (segs[i].lane0 >> 4) == half; ++i) {
          const GemmSegment& g = segs[i];
          const int row = 6 * g.oy - 1 + e;
          if (unsigned(row) >= unsigned(oh)) continue;  // the grid's cropped rows
          const int l0 = g.lane0 & 15, len = g.lane1 - g.lane0;
          const int base = 6 * (g.ox0 - l0) - 1;  // output column of element 0
          const int lo = std::max(6 * l0, -base), hi = std::min(6 * (l0 + len), ow - base);
          const int64_t at = (int64_t(g.img) * s.c_out + oc) * plane + int64_t(row) * ow + base;
          for (int q = 0; q < 6; ++q) {
            const __mmask16 mq = bits_in(lo - 16 * q, hi - 16 * q);
            if (mq) _mm512_mask_storeu_ps(a.dst + at + 16 * q, mq, out[q]);
          }
        }
      }
    }
  }
}

// ---- the panel loop of all three ----

// What run_engine takes from each: the tile grid, the patches (every kStep pixels, kPatch wide)
// and the two transforms.
struct F2x2 {
  static constexpr int kStep = 2, kPatch = 4, kXi = kWinogradXi;
  static GemmConvGeom geom(const Conv2dShape& s) { return winograd_tile_geom(s, 2); }
  static InSeg seg(const Conv2dShape& s, const float* src, const GemmSegment& g) { return in_seg<2, 4>(s, src, g); }
  static void input(const Conv2dShape& s, const InSeg* segs, int nseg, int nseg0, float* vbuf) {
    input_transform<2>(s, segs, nseg, nseg0, vbuf);
  }
  static void output(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                     const float* mbuf) {
    output_transform(s, a, segs, nseg, b, mbuf);
  }
};

struct F4x4 {
  static constexpr int kStep = 4, kPatch = 6, kXi = kWinograd43Xi;
  static GemmConvGeom geom(const Conv2dShape& s) { return winograd_tile_geom(s, 4); }
  static InSeg seg(const Conv2dShape& s, const float* src, const GemmSegment& g) { return in_seg<4, 6>(s, src, g); }
  static void input(const Conv2dShape& s, const InSeg* segs, int nseg, int nseg0, float* vbuf) {
    input_transform43(s, segs, nseg, nseg0, vbuf);
  }
  static void output(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                     const float* mbuf) {
    output_transform43(s, a, segs, nseg, b, mbuf);
  }
};

// The stride-2 4x4 transposed convolution; s is its input side, Conv2dShape{n, c_in, h, w, c_out, 4, 4, 2, 1}.
struct Deconv3x3 {
  static constexpr int kStep = 3, kPatch = 4, kXi = kWinogradXi;
  static GemmConvGeom geom(const Conv2dShape& s) {
    return winograd_deconv_tile_geom(ConvTranspose2dShape{s.n, s.c_in, s.h, s.w, s.c_out, 4, 2, 1});
  }
  static InSeg seg(const Conv2dShape& s, const float* src, const GemmSegment& g) { return in_seg<3, 4>(s, src, g); }
  static void input(const Conv2dShape& s, const InSeg* segs, int nseg, int nseg0, float* vbuf) {
    input_transform<3>(s, segs, nseg, nseg0, vbuf);
  }
  static void output(const Conv2dShape& s, const Conv2dArgs& a, const GemmSegment* segs, int nseg, int64_t b,
                     const float* mbuf) {
    output_transform_deconv(s, a, segs, nseg, b, mbuf);
  }
};

// Bf16: a.weights holds winograd_bf16_pack_oihw's pairs (as uint16), V is rounded to bf16 pairs
// after the input transform, and the GEMMs are the bf16 engine's (gemm_bf16.h, only called where
// the CPU has AVX-512 BF16).
template <class F, bool Bf16 = false>
void run_engine(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  constexpr int xis = F::kXi, patch = F::kPatch;
  const GemmConvGeom tg = F::geom(s);
  const GemmWork work = gemm_work(tg, t.count);  // items as the GEMM engine's (kernels/work_claims.h)
  if (work.items() <= 0) return;
  float* vbuf = scratch;                                        // [xis][c_in][32]
  float* mbuf = scratch + int64_t(xis) * winograd_v_stride(s.c_in);  // [2][xis][8][32]
  const int64_t a_block = int64_t(xis) * s.c_in * kGemmMr;      // packed floats per row block
  const int64_t m_block = int64_t(xis) * kGemmMr * kGemmNr;
  const int64_t pairs = (s.c_in + 1) / 2;
  const int64_t h_block = int64_t(xis) * pairs * kGemmMr * 2;  // bf16 weights per row block
  // Bf16: V as bf16 pairs [xis][pairs][32][2] after the fp32 engine's scratch (winograd_bf16_scratch_floats).
  uint16_t* vh = reinterpret_cast<uint16_t*>(
      scratch + (int64_t(xis) * winograd_v_stride(s.c_in) + 2 * m_block + 15) / 16 * 16);
  GemmSegment segs[kGemmNr], next_segs[kGemmNr];
  InSeg pre[kGemmNr];
  // Planes of 64x64 and more (D1.6): the next panel's input rows are prefetched into L2, a slice
  // per row block, while this panel multiplies. Their channel planes are 16 KiB apart, which the
  // hardware prefetchers do not follow: the input transform was 26% of D1.6 (D1.6 -5 to -15%,
  // graph/D1/bs8 -1.5%). On smaller planes it lost (D1.4, E's layers: 2-10% slower). The patches
  // as gemm_prefetch_b sees them: a patch x patch window of stride kStep per tile.
  const bool prefetch = int64_t(s.h) * s.w >= kWinogradPrefetchPlane;
  GemmConvGeom pg = tg;
  pg.kh = pg.kw = patch;
  pg.stride = F::kStep;
  const int64_t pf_rows = int64_t(s.c_in) * patch * patch;
  ClaimIterator items(t, work.items());
  int64_t item = 0, transformed = -1;  // transformed: the panel whose V is in vbuf
  int nseg = 0;
  while (items.next(&item)) {
    const int64_t p = work.panel(item);
    const IndexRange rows = work.rows(item);
    const int64_t nblocks = rows.size();
    if (transformed != p) {  // V once per panel per thread, for all of its items
      nseg = gemm_panel_segments(tg, p * kGemmNr, segs);
      int nseg0 = 0;
      for (int i = 0; i < nseg; ++i) {
        pre[i] = F::seg(s, a.src, segs[i]);
        nseg0 += segs[i].lane0 < 16;
      }
      F::input(s, pre, nseg, nseg0, vbuf);
      if constexpr (Bf16)
        for (int xi = 0; xi < xis; ++xi)
          gemm_bf16_round_b_pairs(vbuf + int64_t(xi) * winograd_v_stride(s.c_in), s.c_in, vh + int64_t(xi) * pairs * 64);
      transformed = p;
    }
    const int64_t next_item = items.likely_next(item);
    const int64_t next_p = next_item >= 0 ? work.panel(next_item) : -1;
    const int next_nseg = prefetch && next_p >= 0 && next_p != p ? gemm_panel_segments(tg, next_p * kGemmNr, next_segs) : 0;
    // A narrow panel (<= 16 tiles: an 8x8 plane at batch 1) runs two row blocks x 16 lanes per
    // GEMM (the GEMM engine's narrow microkernels), not half-empty 32-lane tiles.
    const bool narrow = tg.cols() - p * kGemmNr <= kGemmNr / 2;
    for (int64_t b = rows.begin; b < rows.end; b += narrow ? 2 : 1) {
      const float* ab = a.weights + b * a_block;
      const bool pair = narrow && b + 1 < rows.end;
      for (int xi = 0; xi < xis; ++xi) {
        if constexpr (Bf16) {
          const uint16_t* ub = reinterpret_cast<const uint16_t*>(a.weights) + b * h_block + xi * pairs * 16;
          const uint16_t* bx = vh + int64_t(xi) * pairs * 64;
          float* mx = mbuf + xi * kGemmMr * kGemmNr;
          if (!narrow) gemm_bf16_micro_8x32(pairs, ub, bx, mx);
          else if (pair) gemm_bf16_micro_16x16(pairs, ub, ub + h_block, bx, mx, mx + m_block);
          else gemm_bf16_micro_8x16(pairs, ub, bx, mx);
          continue;
        }
        const int64_t ax = int64_t(xi) * s.c_in * kGemmMr;
        const float* bx = vbuf + int64_t(xi) * winograd_v_stride(s.c_in);
        float* mx = mbuf + xi * kGemmMr * kGemmNr;
        if (!narrow) avx512_micro::micro_8x32(s.c_in, ab + ax, bx, mx, true);
        else if (pair) avx512_micro::micro_16x16(s.c_in, ab + ax, ab + a_block + ax, bx, mx, mx + m_block, true);
        else avx512_micro::micro_8x16(s.c_in, ab + ax, bx, mx, true);
      }
      F::output(s, a, segs, nseg, b, mbuf);
      if (pair) F::output(s, a, segs, nseg, b + 1, mbuf + m_block);
      if (next_nseg) {
        const int64_t i = b - rows.begin, i1 = std::min<int64_t>(i + (pair ? 2 : 1), nblocks);
        gemm_prefetch_b(pg, a.src, next_segs, next_nseg, false, pf_rows * i / nblocks, pf_rows * i1 / nblocks);
      }
    }
  }
}

}  // namespace

void conv2d_f32_winograd_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  run_engine<F2x2>(s, a, t, scratch);
}

void conv2d_f32_winograd43_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  run_engine<F4x4>(s, a, t, scratch);
}

#if M2D_HAS_AVX512BF16
void conv2d_bf16_winograd_avx512bf16(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a,
                                     const ThreadSplit& t, float* scratch) {
  const Conv2dArgs ca{a.src, reinterpret_cast<const float*>(a.packed), a.bias, a.residual, a.dst, a.act};
  if (tile == WinogradTile::f4x4) run_engine<F4x4, true>(s, ca, t, scratch);
  else run_engine<F2x2, true>(s, ca, t, scratch);
}
#endif

void conv_transpose2d_f32_winograd_avx512(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                          const ThreadSplit& t, float* scratch) {
  run_engine<Deconv3x3>(Conv2dShape{s.n, s.c_in, s.h, s.w, s.c_out, 4, 4, 2, 1},
                        Conv2dArgs{a.src, a.weights, a.bias, nullptr, a.dst, a.act}, t, scratch);
}

}  // namespace m2d

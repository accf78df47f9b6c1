// Single-input-channel convolution, AVX-512 (conv2d_mono.h). Each input row split into its
// stride phases once per thread share, in a ring of kh such rows (two masked loads and one permute
// per 16 phase columns at stride 2; PhaseRing), then per output row, 8 output channels and 32
// output columns the 8x32 tile (16 zmm accumulators; per tap 2 loads from the phase rows and 8
// broadcasts of the packed weights) and its epilogue (bias, residual, activation), stored to dst
// with the row's tail masked. Bit-equal to conv2d_f32_mono_scalar (same taps in the same order,
// fused multiply-adds; tests/kernels).
// Fused with the max-pool after it, the same tile's epilogue pools its row horizontally in
// registers (tile_8x32_pooled) and only those half-width rows are kept (conv2d_mono.h).
#include <immintrin.h>

// gcc 12's intrinsics pass _mm512_undefined_ps() as the unused source of masked builtins
// (_mm512_max_ps), which -Wmaybe-uninitialized then reports in every caller: a known false
// positive of that header, silenced for this file only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>
#include <limits>

#include "kernels/activation_avx512.h"
#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv2d_mono/conv2d_mono.h"
#include "kernels/maxpool2d/maxpool_row_avx512.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

constexpr int kMaxTaps = 64;

inline __mmask16 bits_in(int lo, int hi) {  // bits [lo, hi) of 16, clipped; empty when hi <= lo
  lo = std::max(lo, 0);
  hi = std::min(hi, 16);
  if (hi <= lo) return 0;
  return __mmask16(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

// The phase rows of input row y, zero outside the plane: phase ph column j = input (y, s (j - left)
// + ph), at out + ph * width. Columns [used, width) are zeroed once per call (zero_tails).
void build_row(const Conv2dShape& s, const MonoGeom& m, const float* plane, int y, float* out) {
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const bool inside = y >= 0 && y < s.h;
  const float* row = plane + int64_t(y) * s.w;  // only read when inside
  for (int ph = 0; ph < s.stride; ++ph) {
    float* prow = out + int64_t(ph) * m.width;
    for (int j0 = 0; j0 < m.used; j0 += 16) {
      __m512 v = _mm512_setzero_ps();
      if (inside) {
        // Input columns x0 + e (e < 16 s): in the plane when -x0 <= e < w - x0. Masked-off
        // lanes are not read (the window may start before the row or run past it).
        const int x0 = s.stride * (j0 - m.left) + ph;
        if (s.stride == 1) {
          v = _mm512_maskz_loadu_ps(bits_in(-x0, s.w - x0), row + x0);
        } else {
          const __m512 w0 = _mm512_maskz_loadu_ps(bits_in(-x0, s.w - x0), row + x0);
          const __m512 w1 = _mm512_maskz_loadu_ps(bits_in(-x0 - 16, s.w - x0 - 16), row + x0 + 16);
          v = _mm512_permutex2var_ps(w0, even, w1);
        }
      }
      _mm512_storeu_ps(prow + j0, v);
    }
  }
}

// The input rows' phase rows in a ring of kh slots (input row y of image img in slot y mod kh):
// consecutive output rows share kh - stride of their kh input rows, so each input row is split
// once per thread share, not once per output row that reads it (that was 13% of the stem, perf).
// Any output row order works (rows claimed from the back come in descending order).
class PhaseRing {
 public:
  PhaseRing(const Conv2dShape& s, const MonoGeom& m, float* scratch) : s_(s), m_(m), scratch_(scratch) {
    // Tap kx of output column 0 within its input row's slot: tap (0, kx)'s offset, as slot 0 lies
    // where kernel row 0's phase rows did.
    for (int kx = 0; kx < s.kw; ++kx) col_[kx] = conv2d_mono_tap_offset(s, m, 0, kx);
    std::fill(held_, held_ + kMaxRows, int64_t(-1));
  }
  // Makes output row oy of image img readable: its input rows in the ring, off[ky * kw + kx] =
  // where tap (ky, kx) of output column 0 lies in scratch.
  void prepare(const float* src, int img, int oy, int64_t* off) {
    const int64_t slot_floats = int64_t(s_.stride) * m_.width;
    for (int ky = 0; ky < s_.kh; ++ky) {
      const int y = oy * s_.stride - s_.pad + ky;
      const int slot = ((y % s_.kh) + s_.kh) % s_.kh;
      const int64_t key = int64_t(img) * (s_.h + 2 * s_.pad + s_.kh) + (y + s_.pad);  // y + pad >= 0
      float* at = scratch_ + slot * slot_floats;
      if (held_[slot] != key) {
        build_row(s_, m_, src + int64_t(img) * s_.h * s_.w, y, at);
        held_[slot] = key;
      }
      for (int kx = 0; kx < s_.kw; ++kx) off[ky * s_.kw + kx] = slot * slot_floats + col_[kx];
    }
  }

 private:
  static constexpr int kMaxRows = kMaxTaps;  // kh <= kh * kw <= 64
  const Conv2dShape& s_;
  const MonoGeom& m_;
  float* scratch_;
  int64_t col_[kMaxTaps];
  int64_t held_[kMaxRows];
};

void zero_tails(const Conv2dShape& s, const MonoGeom& m, float* scratch) {
  const int from = (m.used + 15) / 16 * 16;  // build_row writes whole 16-column chunks
  for (int r = 0; r < s.kh * s.stride; ++r) std::fill(scratch + int64_t(r) * m.width + from, scratch + int64_t(r + 1) * m.width, 0.f);
}

// 8 output channels x 32 output columns of one row: acc = sum over taps of w[tap][r] x phase
// row at off[tap] + lane, in tap order; then row(r, lanes 0-15, lanes 16-31) for r = 0..7.
// Everything inlines; row must not call anything (a call would keep the 16 accumulators on the
// stack through the loop: every zmm is caller-saved).
template <class Row>
__attribute__((always_inline)) inline void tile_8x32_rows(int taps, const float* w, const float* rows,
                                                          const int64_t* off, Row&& row) {
  __m512 c0a, c0b, c1a, c1b, c2a, c2b, c3a, c3b, c4a, c4b, c5a, c5b, c6a, c6b, c7a, c7b;
  c0a = c0b = c1a = c1b = c2a = c2b = c3a = c3b = _mm512_setzero_ps();
  c4a = c4b = c5a = c5b = c6a = c6b = c7a = c7b = _mm512_setzero_ps();
  for (int k = 0; k < taps; ++k) {
    const float* b = rows + off[k];
    const __m512 b0 = _mm512_loadu_ps(b), b1 = _mm512_loadu_ps(b + 16);
#define M2D_FMA(r)                                       \
  {                                                      \
    const __m512 ar = _mm512_set1_ps(w[r]);              \
    c##r##a = _mm512_fmadd_ps(ar, b0, c##r##a);          \
    c##r##b = _mm512_fmadd_ps(ar, b1, c##r##b);          \
  }
    M2D_FMA(0) M2D_FMA(1) M2D_FMA(2) M2D_FMA(3) M2D_FMA(4) M2D_FMA(5) M2D_FMA(6) M2D_FMA(7)
#undef M2D_FMA
    w += kGemmMr;
  }
  row(0, c0a, c0b); row(1, c1a, c1b); row(2, c2a, c2b); row(3, c3a, c3b);
  row(4, c4a, c4b); row(5, c5a, c5b); row(6, c6a, c6b); row(7, c7a, c7b);
}

// The tile's epilogue to dst: bias, residual, activation; the row's tail (lanes) masked.
inline void tile_8x32(int taps, const float* w, const float* rows, const int64_t* off, const float* bias, int oc0,
                      int c_out, const float* residual, float* dst, int64_t ch_stride, int lanes, Activation act) {
  const __mmask16 mlo = bits_in(0, lanes), mhi = bits_in(0, lanes - 16);
  tile_8x32_rows(taps, w, rows, off, [&](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    const int oc = oc0 + r;
    if (oc >= c_out) return;
    const int64_t at = int64_t(r) * ch_stride;
    const __m512 bv = _mm512_set1_ps(bias ? bias[oc] : 0.f);
    lo = _mm512_add_ps(lo, bv);
    hi = _mm512_add_ps(hi, bv);
    if (residual) {
      lo = _mm512_add_ps(lo, _mm512_maskz_loadu_ps(mlo, residual + at));
      hi = _mm512_add_ps(hi, _mm512_maskz_loadu_ps(mhi, residual + at + 16));
    }
    _mm512_mask_storeu_ps(dst + at, mlo, avx512_epilogue::activate(lo, act));
    _mm512_mask_storeu_ps(dst + at + 16, mhi, avx512_epilogue::activate(hi, act));
  });
}

// The tile's epilogue for the fused max-pool: bias and activation, then each row's 16 horizontal
// pool maxima (avx512_pool::hmax3 of columns 2j-1, 2j, 2j+1 of the tile's 32) to hdst + r *
// h_stride. Column 2j-1 of j = 0 is the previous tile's last (its odd columns are kept in
// prev_odd[r]: -inf before a row's first tile). A full 32-column tile (out_w % 32 == 0).
inline void tile_8x32_pooled(int taps, const float* w, const float* rows, const int64_t* off, const float* bias,
                             int oc0, int c_out, float* hdst, int64_t h_stride, Activation act, __m512* prev_odd) {
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  tile_8x32_rows(taps, w, rows, off, [&](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    const int oc = oc0 + r;
    if (oc >= c_out) return;
    const __m512 bv = _mm512_set1_ps(bias ? bias[oc] : 0.f);
    lo = avx512_epilogue::activate(_mm512_add_ps(lo, bv), act);
    hi = avx512_epilogue::activate(_mm512_add_ps(hi, bv), act);
    const __m512 mid = _mm512_permutex2var_ps(lo, even, hi), right = _mm512_permutex2var_ps(lo, odd, hi);
    // left[j] = right[j - 1]; lane 0 = lane 15 of the previous tile's right.
    const __m512 left = _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(right),
                                                                _mm512_castps_si512(prev_odd[r]), 15));
    prev_odd[r] = right;
    _mm512_storeu_ps(hdst + int64_t(r) * h_stride, avx512_pool::hmax3(left, mid, right));
  });
}

// Output row oy of image img, every channel: out (+ residual) at out + oc * ch_stride + ox.
void conv_row(const Conv2dShape& s, PhaseRing& ring, const Conv2dArgs& a, int img, int oy, const float* residual,
              float* out, int64_t ch_stride, float* rows) {
  const int ow = s.out_w(), taps = s.kh * s.kw, blocks = (s.c_out + kGemmMr - 1) / kGemmMr;
  int64_t off[kMaxTaps];
  ring.prepare(a.src, img, oy, off);
  for (int b = 0; b < blocks; ++b) {
    const float* w = a.weights + int64_t(b) * taps * kGemmMr;
    const int64_t at = int64_t(b) * kGemmMr * ch_stride;
    for (int ox0 = 0; ox0 < ow; ox0 += 32)
      tile_8x32(taps, w, rows + ox0, off, a.bias, b * kGemmMr, s.c_out, residual ? residual + at + ox0 : nullptr,
                out + at + ox0, ch_stride, std::min(32, ow - ox0), a.act);
  }
}

// Output row oy of image img, every channel, pooled horizontally (tile_8x32_pooled): h row at
// hrow + oc * (ow / 2) + j.
void conv_row_pooled(const Conv2dShape& s, PhaseRing& ring, const Conv2dArgs& a, int img, int oy, float* hrow,
                     float* rows) {
  const int ow = s.out_w(), pw = ow / 2, taps = s.kh * s.kw, blocks = (s.c_out + kGemmMr - 1) / kGemmMr;
  int64_t off[kMaxTaps];
  ring.prepare(a.src, img, oy, off);
  const __m512 ninf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  for (int b = 0; b < blocks; ++b) {
    const float* w = a.weights + int64_t(b) * taps * kGemmMr;
    __m512 prev_odd[kGemmMr];
    for (__m512& v : prev_odd) v = ninf;  // column -1: the padding
    for (int ox0 = 0; ox0 < ow; ox0 += 32)
      tile_8x32_pooled(taps, w, rows + ox0, off, a.bias, b * kGemmMr, s.c_out,
                       hrow + int64_t(b) * kGemmMr * pw + ox0 / 2, pw, a.act, prev_odd);
  }
}

}  // namespace

void conv2d_f32_mono_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const MonoGeom m = conv2d_mono_geom(s);
  const int oh = s.out_h(), ow = s.out_w();
  const int64_t rows = int64_t(s.n) * oh;
  if (split_range(rows, t).size() <= 0) return;
  zero_tails(s, m, scratch);
  PhaseRing ring(s, m, scratch);
  const int64_t plane_out = int64_t(oh) * ow;
  ClaimIterator items(t, rows);  // output rows (kernels/work_claims.h)
  for (int64_t row = 0; items.next(&row);) {
    const int img = int(row / oh), oy = int(row % oh);
    const int64_t at = int64_t(img) * s.c_out * plane_out + int64_t(oy) * ow;
    conv_row(s, ring, a, img, oy, a.residual ? a.residual + at : nullptr, a.dst + at, plane_out, scratch);
  }
}

void conv2d_f32_mono_maxpool_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const MonoGeom m = conv2d_mono_geom(s);
  const int oh = s.out_h(), ow = s.out_w(), ph = oh / 2, pw = ow / 2;
  const int64_t prows = int64_t(s.n) * ph;
  if (split_range(prows, t).size() <= 0) return;
  zero_tails(s, m, scratch);
  PhaseRing phases(s, m, scratch);
  // A ring of three convolution rows, each already pooled horizontally: 3 x [c_out][pw] (24 KiB
  // on E; the full rows were 48 KiB, all of L1 next to the weights and phase rows: this layer ran
  // at 61-65% of the peak, the plain single-channel engine at 81%).
  float* ring = scratch + (conv2d_mono_scratch_floats(s) + 15) / 16 * 16;
  const int64_t ring_row = int64_t(s.c_out) * pw;
  int64_t held[3] = {-1, -1, -1};  // the convolution row (img * oh + y) each ring slot holds
  // Pooled rows, claimed (kernels/work_claims.h): rows taken from the back of another thread's
  // share come in descending order, and the ring serves them as it serves ascending ones (each
  // needs two new convolution rows, three at a jump).
  ClaimIterator items(t, prows);
  for (int64_t prow = 0; items.next(&prow);) {
    const int img = int(prow / ph), py = int(prow % ph);
    const int y0 = std::max(2 * py - 1, 0), y1 = 2 * py + 1;  // y1 < oh: oh is even
    for (int y = y0; y <= y1; ++y) {
      const int64_t want = int64_t(img) * oh + y;
      if (held[y % 3] == want) continue;
      conv_row_pooled(s, phases, a, img, y, ring + (y % 3) * ring_row, scratch);
      held[y % 3] = want;
    }
    // The rows' maxima top to bottom, as maxpool_row_3x3s2 takes them.
    float* dst = a.dst + (int64_t(img) * s.c_out * ph + py) * pw;
    for (int oc = 0; oc < s.c_out; ++oc) {
      const float* window[3];
      for (int y = y0; y <= y1; ++y) window[y - y0] = ring + (y % 3) * ring_row + int64_t(oc) * pw;
      for (int j = 0; j < pw; j += 16) {
        __m512 v = _mm512_loadu_ps(window[0] + j);
        for (int i = 1; i <= y1 - y0; ++i) v = avx512_pool::vmax(v, _mm512_loadu_ps(window[i] + j));
        _mm512_storeu_ps(dst + int64_t(oc) * ph * pw + j, v);
      }
    }
  }
}

}  // namespace m2d

// Single-input-channel convolution, AVX-512 (conv2d_mono.h). Per output row: its kh input rows
// split into stride phases in scratch (two masked loads and one permute per 16 phase columns at
// stride 2), then per 8 output channels and 32 output columns the 8x32 tile (16 zmm accumulators;
// per tap 2 loads from the phase rows and 8 broadcasts of the packed weights) and its epilogue
// (bias, residual, activation), stored to dst with the row's tail masked. Bit-equal to
// conv2d_f32_mono_scalar (same taps in the same order, fused multiply-adds; tests/kernels).
#include <immintrin.h>

// gcc 12's intrinsics pass _mm512_undefined_ps() as the unused source of masked builtins
// (_mm512_max_ps), which -Wmaybe-uninitialized then reports in every caller: a known false
// positive of that header, silenced for this file only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>

#include "kernels/activation_avx512.h"
#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv2d_mono/conv2d_mono.h"
#include "kernels/maxpool2d/maxpool_row_avx512.h"

namespace m2d {
namespace {

constexpr int kMaxTaps = 64;

inline __mmask16 bits_in(int lo, int hi) {  // bits [lo, hi) of 16, clipped; empty when hi <= lo
  lo = std::max(lo, 0);
  hi = std::min(hi, 16);
  if (hi <= lo) return 0;
  return __mmask16(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

// The phase rows of output row oy: row (ky, ph) column j = input (s oy + ky - pad, s (j - left) + ph),
// zero outside the plane. Columns [used, width) are zeroed once per call (zero_tails).
void build_rows(const Conv2dShape& s, const MonoGeom& m, const float* plane, int oy, float* scratch) {
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  for (int ky = 0; ky < s.kh; ++ky) {
    const int y = oy * s.stride + ky - s.pad;
    const bool inside = y >= 0 && y < s.h;
    const float* row = plane + int64_t(y) * s.w;  // only read when inside
    for (int ph = 0; ph < s.stride; ++ph) {
      float* prow = scratch + int64_t(ky * s.stride + ph) * m.width;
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
}

void zero_tails(const Conv2dShape& s, const MonoGeom& m, float* scratch) {
  const int from = (m.used + 15) / 16 * 16;  // build_rows writes whole 16-column chunks
  for (int r = 0; r < s.kh * s.stride; ++r) std::fill(scratch + int64_t(r) * m.width + from, scratch + int64_t(r + 1) * m.width, 0.f);
}

// 8 output channels x 32 output columns of one row: acc = sum over taps of w[tap][r] x phase
// row at off[tap] + lane, in tap order.
inline void tile_8x32(int taps, const float* w, const float* rows, const int64_t* off, const float* bias, int oc0,
                      int c_out, const float* residual, float* dst, int64_t ch_stride, int lanes, Activation act) {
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
  const __mmask16 mlo = bits_in(0, lanes), mhi = bits_in(0, lanes - 16);
  const auto put = [&](int r, __m512 lo, __m512 hi) {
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
  };
  put(0, c0a, c0b); put(1, c1a, c1b); put(2, c2a, c2b); put(3, c3a, c3b);
  put(4, c4a, c4b); put(5, c5a, c5b); put(6, c6a, c6b); put(7, c7a, c7b);
}

// The tap offsets of s in the phase rows (conv2d_mono_tap_offset), off[ky * kw + kx].
void tap_offsets(const Conv2dShape& s, const MonoGeom& m, int64_t* off) {
  for (int ky = 0; ky < s.kh; ++ky)
    for (int kx = 0; kx < s.kw; ++kx) off[ky * s.kw + kx] = conv2d_mono_tap_offset(s, m, ky, kx);
}

// Output row oy of image img, every channel: out (+ residual) at out + oc * ch_stride + ox.
void conv_row(const Conv2dShape& s, const MonoGeom& m, const int64_t* off, const Conv2dArgs& a, int img, int oy,
              const float* residual, float* out, int64_t ch_stride, float* rows) {
  const int ow = s.out_w(), taps = s.kh * s.kw, blocks = (s.c_out + kGemmMr - 1) / kGemmMr;
  build_rows(s, m, a.src + int64_t(img) * s.h * s.w, oy, rows);
  for (int b = 0; b < blocks; ++b) {
    const float* w = a.weights + int64_t(b) * taps * kGemmMr;
    const int64_t at = int64_t(b) * kGemmMr * ch_stride;
    for (int ox0 = 0; ox0 < ow; ox0 += 32)
      tile_8x32(taps, w, rows + ox0, off, a.bias, b * kGemmMr, s.c_out, residual ? residual + at + ox0 : nullptr,
                out + at + ox0, ch_stride, std::min(32, ow - ox0), a.act);
  }
}

}  // namespace

void conv2d_f32_mono_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const MonoGeom m = conv2d_mono_geom(s);
  const int oh = s.out_h(), ow = s.out_w();
  const IndexRange rows = split_range(int64_t(s.n) * oh, t);
  if (rows.size() <= 0) return;
  int64_t off[kMaxTaps];
  tap_offsets(s, m, off);
  zero_tails(s, m, scratch);
  const int64_t plane_out = int64_t(oh) * ow;
  for (int64_t row = rows.begin; row < rows.end; ++row) {
    const int img = int(row / oh), oy = int(row % oh);
    const int64_t at = int64_t(img) * s.c_out * plane_out + int64_t(oy) * ow;
    conv_row(s, m, off, a, img, oy, a.residual ? a.residual + at : nullptr, a.dst + at, plane_out, scratch);
  }
}

void conv2d_f32_mono_maxpool_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const MonoGeom m = conv2d_mono_geom(s);
  const int oh = s.out_h(), ow = s.out_w(), ph = oh / 2, pw = ow / 2;
  const IndexRange prows = split_range(int64_t(s.n) * ph, t);
  if (prows.size() <= 0) return;
  int64_t off[kMaxTaps];
  tap_offsets(s, m, off);
  zero_tails(s, m, scratch);
  float* ring = scratch + (conv2d_mono_scratch_floats(s) + 15) / 16 * 16;  // 3 x [c_out][ow]
  const int64_t ring_row = int64_t(s.c_out) * ow;
  int64_t held[3] = {-1, -1, -1};  // the convolution row (img * oh + y) each ring slot holds
  for (int64_t prow = prows.begin; prow < prows.end; ++prow) {
    const int img = int(prow / ph), py = int(prow % ph);
    const int y0 = std::max(2 * py - 1, 0), y1 = 2 * py + 1;  // y1 < oh: oh is even
    for (int y = y0; y <= y1; ++y) {
      const int64_t want = int64_t(img) * oh + y;
      if (held[y % 3] == want) continue;
      conv_row(s, m, off, a, img, y, nullptr, ring + (y % 3) * ring_row, ow, scratch);
      held[y % 3] = want;
    }
    float* dst = a.dst + (int64_t(img) * s.c_out * ph + py) * pw;
    for (int oc = 0; oc < s.c_out; ++oc) {
      const float* window[3];
      for (int y = y0; y <= y1; ++y) window[y - y0] = ring + (y % 3) * ring_row + int64_t(oc) * ow;
      avx512_pool::maxpool_row_3x3s2(window, y1 - y0 + 1, ow, pw, dst + int64_t(oc) * ph * pw);
    }
  }
}

}  // namespace m2d

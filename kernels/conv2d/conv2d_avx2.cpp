// Implicit-GEMM convolution engine, AVX2 + FMA. Same geometry, packed A and loop nest as the
// AVX-512 engine (conv2d_avx512.cpp), so one packer serves both. 16 ymm registers cannot hold an
// 8x32 tile, so the microkernel covers it as four 4x16 sub-tiles: 8 accumulators + 2 B vectors +
// 1 broadcast per k. Masks are built from lane-index compares; the strided dst of transposed-conv
// phases is stored lane by lane (AVX2 has no scatter). Checked against conv2d_f32_nchw_ref and
// gemm_conv_f32_scalar (tests/kernels/test_conv2d.cpp), also with M2D_MAX_ISA=avx2.
#include <immintrin.h>

#include <algorithm>
#include <cmath>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

// All-ones in lanes [lo, hi) of 8 (lo, hi relative to this 8-lane quarter; may lie outside).
inline __m256i lane_mask8(int lo, int hi) {
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  return _mm256_and_si256(_mm256_cmpgt_epi32(lane, _mm256_set1_epi32(lo - 1)),
                          _mm256_cmpgt_epi32(_mm256_set1_epi32(hi), lane));
}

// A prefetch distance in floats (2 KiB): A is read in memory order, see conv2d_avx512.cpp.
constexpr int kPrefetchA = 512;

// c [4 rows, stride 32][16] (+)= a [kc][8 stride, 4 used] x b [kc][32 stride, 16 used].
void micro_4x16(int64_t kc, const float* a, const float* b, float* c, bool init) {
  __m256 c0a, c0b, c1a, c1b, c2a, c2b, c3a, c3b;
  if (init) {
    c0a = c0b = c1a = c1b = c2a = c2b = c3a = c3b = _mm256_setzero_ps();
  } else {
#define M2D_LOAD(r) c##r##a = _mm256_load_ps(c + 32 * r); c##r##b = _mm256_load_ps(c + 32 * r + 8);
    M2D_LOAD(0) M2D_LOAD(1) M2D_LOAD(2) M2D_LOAD(3)
#undef M2D_LOAD
  }
  for (int64_t k = 0; k < kc; ++k) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchA), _MM_HINT_T0);
    const __m256 b0 = _mm256_load_ps(b), b1 = _mm256_load_ps(b + 8);
#define M2D_FMA(r)                                 \
  {                                                \
    const __m256 ar = _mm256_broadcast_ss(a + r);  \
    c##r##a = _mm256_fmadd_ps(ar, b0, c##r##a);    \
    c##r##b = _mm256_fmadd_ps(ar, b1, c##r##b);    \
  }
    M2D_FMA(0) M2D_FMA(1) M2D_FMA(2) M2D_FMA(3)
#undef M2D_FMA
    a += kGemmMr;
    b += kGemmNr;
  }
#define M2D_STORE(r) _mm256_store_ps(c + 32 * r, c##r##a); _mm256_store_ps(c + 32 * r + 8, c##r##b);
  M2D_STORE(0) M2D_STORE(1) M2D_STORE(2) M2D_STORE(3)
#undef M2D_STORE
}

// narrow: the panel has <= 16 columns, so the second half (all padding) is skipped.
void micro_8x32(int64_t kc, const float* a, const float* b, float* c, bool init, bool narrow) {
  for (int rh = 0; rh < 2; ++rh)
    for (int ch = 0; ch < (narrow ? 1 : 2); ++ch) micro_4x16(kc, a + 4 * rh, b + 16 * ch, c + 4 * rh * kGemmNr + 16 * ch, init);
}

void pack_b(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg, bool dense_1x1,
            int64_t k0, int64_t k1, float* bbuf) {
  const int64_t plane = int64_t(g.h) * g.w;
  if (dense_1x1) {
    const float* base = src + int64_t(segs[0].img) * g.c_in * plane + int64_t(segs[0].oy) * g.w + segs[0].ox0;
    for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
      const float* row = base + k * plane;
      for (int q = 0; q < 4; ++q) _mm256_store_ps(bbuf + 8 * q, _mm256_loadu_ps(row + 8 * q));
    }
    return;
  }
  const int taps = g.kh * g.kw;
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  for (int64_t k = k0; k < k1; ++k, bbuf += kGemmNr) {
    const int ic = int(k / taps), tap = int(k % taps);
    const int ky = tap / g.kw, kx = tap % g.kw;
    __m256 v[4] = {_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps()};
    for (int i = 0; i < nseg; ++i) {
      const GemmSegment& s = segs[i];
      const int y = s.oy * g.stride + ky - g.pad_y;
      if (y < 0 || y >= g.h) continue;
      const float* row = src + (int64_t(s.img) * g.c_in + ic) * plane + int64_t(y) * g.w;
      const int x0 = s.ox0 * g.stride + kx - g.pad_x;  // input column of lane s.lane0
      for (int q = s.lane0 >> 3; q <= (s.lane1 - 1) >> 3; ++q) {
        const int l0 = s.lane0 - 8 * q, l1 = s.lane1 - 8 * q;  // relative to quarter q
        if (g.stride == 1) {
          const int lo = std::max(l0, l0 - x0), hi = std::min(l1, l0 - x0 + g.w);
          if (lo >= hi || hi <= 0 || lo >= 8) continue;
          const __m256i m = lane_mask8(lo, hi);
          // Blend: maskload zeroes unselected lanes, and lanes of other segments are kept.
          v[q] = _mm256_blendv_ps(v[q], _mm256_maskload_ps(row + (x0 - l0), m), _mm256_castsi256_ps(m));
        } else {
          const __m256i x = _mm256_add_epi32(_mm256_set1_epi32(x0 - l0 * g.stride),
                                             _mm256_mullo_epi32(lane, _mm256_set1_epi32(g.stride)));
          const __m256i m = _mm256_and_si256(
              lane_mask8(l0, l1), _mm256_and_si256(_mm256_cmpgt_epi32(x, _mm256_set1_epi32(-1)),
                                                   _mm256_cmpgt_epi32(_mm256_set1_epi32(g.w), x)));
          if (_mm256_testz_si256(m, m)) continue;
          v[q] = _mm256_mask_i32gather_ps(v[q], row, x, _mm256_castsi256_ps(m), 4);
        }
      }
    }
    for (int q = 0; q < 4; ++q) _mm256_store_ps(bbuf + 8 * q, v[q]);
  }
}

inline __m256 activate(__m256 v, Activation act) {
  if (act == Activation::relu) return _mm256_max_ps(v, _mm256_setzero_ps());
  if (act == Activation::sigmoid) {
    alignas(32) float t[8];
    _mm256_store_ps(t, v);
    for (float& x : t) x = 1.f / (1.f + std::exp(-x));
    return _mm256_load_ps(t);
  }
  return v;
}

void epilogue(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
              int64_t block0, int64_t block1, const float* cpanel) {
  for (int64_t b = block0; b < block1; ++b)
    for (int r = 0; r < kGemmMr; ++r) {
      const int oc = int(b) * kGemmMr + r;
      if (oc >= g.c_out) return;
      const float* crow = cpanel + ((b - block0) * kGemmMr + r) * kGemmNr;
      const float bias_s = a.bias ? a.bias[oc] : 0.f;
      const __m256 bias = _mm256_set1_ps(bias_s);
      for (int i = 0; i < nseg; ++i) {
        const GemmSegment& s = segs[i];
        const int64_t at = s.img * g.dst_img + oc * g.dst_ch + int64_t(s.oy * g.y_step + g.y_off) * g.dst_row +
                           int64_t(s.ox0) * g.x_step + g.x_off;  // dst index of lane s.lane0
        if (g.x_step != 1) {
          for (int l = s.lane0; l < s.lane1; ++l) {
            const int64_t o = at + int64_t(l - s.lane0) * g.x_step;
            float v = crow[l] + bias_s;
            if (a.residual) v += a.residual[o];
            if (a.act == Activation::relu) v = v > 0.f ? v : 0.f;
            else if (a.act == Activation::sigmoid) v = 1.f / (1.f + std::exp(-v));
            a.dst[o] = v;
          }
          continue;
        }
        for (int q = s.lane0 >> 3; q <= (s.lane1 - 1) >> 3; ++q) {
          const int l0 = s.lane0 - 8 * q;
          const __m256i m = lane_mask8(l0, s.lane1 - 8 * q);
          __m256 v = _mm256_add_ps(_mm256_load_ps(crow + 8 * q), bias);
          if (l0 <= 0 && s.lane1 - 8 * q >= 8) {  // the whole quarter: plain load/store (maskmov is slow)
            if (a.residual) v = _mm256_add_ps(v, _mm256_loadu_ps(a.residual + (at - l0)));
            _mm256_storeu_ps(a.dst + (at - l0), activate(v, a.act));
            continue;
          }
          if (a.residual) v = _mm256_add_ps(v, _mm256_maskload_ps(a.residual + (at - l0), m));
          _mm256_maskstore_ps(a.dst + (at - l0), m, activate(v, a.act));
        }
      }
    }
}

}  // namespace

void gemm_conv_f32_avx2(const GemmConvGeom& g, const GemmConvArgs& a, const ThreadSplit& t, float* scratch) {
  const GemmWork work = gemm_work(g, t.count);
  if (work.items() <= 0) return;
  const int64_t k_total = g.k();
  float* bbuf = scratch;
  float* cpanel = scratch + std::min<int64_t>(std::max<int64_t>(k_total, 1), kGemmKc) * kGemmNr;  // after B (gemm_scratch_floats)
  // The B chunk after the current one (next K chunk of this panel, or the next panel's first)
  // is prefetched a slice per row block, so the multiply hides the strided src reads; each row
  // block's epilogue runs as soon as its last chunk is done (docs/decisions/002-conv-engine.md).
  // Items as in the AVX-512 engine (kernels/work_claims.h): "next" is this thread's likely next
  // item, and a panel's B, packed once (whole K), serves all of its items.
  GemmSegment seg_buf[2][kGemmNr];
  GemmSegment* segs = seg_buf[0];
  GemmSegment* next_segs = seg_buf[1];
  int64_t seg_panel = -1, packed_panel = -1;  // the panel segs describes / whose whole-K B is in bbuf
  int nseg = 0;
  // Only where it measured a gain: strided layers (each panel's src rows are new and 4 KiB
  // apart) and 1x1 layers on planes of >= 256 pixels. Stride-1 kxk layers re-read most rows from
  // the previous panel, and the small-plane 1x1 layers (src <= 2 MiB, in L2) lost 5-15% with it.
  const bool prefetch = g.stride > 1 || (g.kh * g.kw == 1 && int64_t(g.h) * g.w >= 256);
  ClaimIterator items(t, work.items(), work.panels > 1 ? 1 : 0);
  int64_t item = 0, predicted = -1;  // predicted: the item the previous one prefetched for
  while (items.next(&item)) {
    const int64_t p = work.panel(item);
    const IndexRange rows = work.rows(item);
    if (seg_panel != p) nseg = gemm_panel_segments(g, p * kGemmNr, segs), seg_panel = p;
    const int64_t col0 = p * kGemmNr;
    const bool dense_1x1 = gemm_panel_is_dense(g, col0);
    const bool narrow = g.cols() - col0 <= kGemmNr / 2;  // only the first half has columns
    const GemmNext next = gemm_next(g, work, items.likely_next(item), p, next_segs);
    const bool has_next_panel = next.new_panel;
    const GemmSegment* next_item_segs = has_next_panel ? next_segs : segs;  // the next item's residual
    const int next_item_nseg = has_next_panel ? next.nseg : nseg;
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
      if (!(k0 == 0 && kc == k_total && packed_panel == p)) pack_b(g, a.src, segs, nseg, dense_1x1, k0, k0 + kc, bbuf);
      packed_panel = kc == k_total ? p : -1;
      for (int64_t b = rows.begin; b < rows.end; ++b) {
        const int64_t i = b - rows.begin;
        if (last_chunk && a.residual) {  // the next block's residual, one step ahead of its epilogue
          if (b + 1 < rows.end) gemm_prefetch_residual(g, a, segs, nseg, b + 1, b + 2);
          else if (next.item >= 0)
            gemm_prefetch_residual(g, a, next_item_segs, next_item_nseg, next.rows.begin, next.rows.begin + 1);
          if (b == rows.begin && item != predicted) gemm_prefetch_residual(g, a, segs, nseg, b, b + 1);
        }
        micro_8x32(kc, a.packed + (b * k_total + k0) * kGemmMr, bbuf, cpanel + i * kGemmMr * kGemmNr, k0 == 0, narrow);
        // The last chunk finishes this block: its epilogue runs now, while the tile is in L1.
        if (last_chunk) epilogue(g, a, segs, nseg, b, b + 1, cpanel + i * kGemmMr * kGemmNr);
        if (prefetch && nk1 > nk0 && i % 4 == 0)  // slices of 4 blocks: fewer calls
          gemm_prefetch_b(g, a.src, pseg, pn, pdense, nk0 + (nk1 - nk0) * i / nblocks,
                          nk0 + (nk1 - nk0) * std::min<int64_t>(i + 4, nblocks) / nblocks);
      }
    }
    if (k_total == 0) epilogue(g, a, segs, nseg, rows.begin, rows.end, cpanel);
    if (has_next_panel) std::swap(segs, next_segs), nseg = next.nseg, seg_panel = next.panel;
    predicted = next.item;
  }
}

}  // namespace m2d

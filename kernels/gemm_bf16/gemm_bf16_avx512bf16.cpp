// The bf16 implicit-GEMM engine, AVX-512 BF16. Geometry, im2col and epilogue are the fp32 AVX-512
// engine's (kernels/conv2d/conv2d_avx512.cpp): a panel's B chunk is packed in fp32, then rounded
// to bf16 pairs [kc/2][32 columns][2] (vcvtne2ps2bf16 + one permute per 16 columns), and each
// 8x32 tile is the k loop of vdpbf16ps over pairs: per pair 2 loads of B, 8 broadcasts of a
// weight pair (32 bits), 16 vdpbf16ps = 512 multiply-adds, twice the fp32 tile's per instruction.
// Narrow panels (<= 16 columns: the 4x4 layers at batch 1, linear layers) take two row blocks
// x 16 columns, so they still have 16 independent accumulators. Tails: zero rows of A past
// c_out, a zero k past an odd K, masked lanes in the epilogue, as in the fp32 engine.
// Checked against gemm_conv_bf16_scalar (bit-exact without sigmoid) and conv2d_f32_nchw_ref
// (tests/kernels/test_gemm_bf16.cpp).
#include <immintrin.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>

#include "kernels/activation_avx512.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

// A is streamed once per panel: prefetch it 4 KiB ahead, non-temporal, as the fp32 engine does.
constexpr int kPrefetchPairs = 128;  // 128 pairs x 8 channels x 2 x 2 bytes = 4 KiB

inline __m512bh as_bh(__m512i v) { return (__m512bh)v; }

// bbuf rows [0, kc) (32 floats each) -> bh [(kc+1)/2][32][2] bf16 (an odd kc's last pair gets a zero).
void round_b_pairs(const float* bbuf, int64_t kc, uint16_t* bh) {
  // Element 2c = even row's column c (lane c of the lower half), 2c + 1 = odd row's (lane 16 + c).
  const __m512i interleave = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7,
                                              22, 6, 21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  for (int64_t k = 0; k < kc; k += 2, bbuf += 2 * kGemmNr, bh += 2 * kGemmNr) {
    const bool odd = k + 1 < kc;
    for (int h = 0; h < 2; ++h) {
      const __m512 even = _mm512_load_ps(bbuf + 16 * h);
      const __m512 oddv = odd ? _mm512_load_ps(bbuf + kGemmNr + 16 * h) : _mm512_setzero_ps();
      const __m512i both = (__m512i)_mm512_cvtne2ps_pbh(oddv, even);  // [even 0-15 | odd 0-15]
      _mm512_store_si512(bh + 32 * h, _mm512_permutexvar_epi16(interleave, both));
    }
  }
}

// A dense 1x1 panel (gemm_panel_is_dense: B's row k is the 32 floats at base + k * plane)
// rounded straight from src into bh, rows [k0, k1) (k0 even), without the fp32 copy in bbuf:
// the same conversion and interleave as round_b_pairs, so the same bits.
void round_b_pairs_dense(const float* base, int64_t plane, int64_t k0, int64_t k1, uint16_t* bh) {
  const __m512i interleave = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7,
                                              22, 6, 21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  for (int64_t k = k0; k < k1; k += 2, bh += 2 * kGemmNr) {
    const float* even = base + k * plane;
    const bool odd = k + 1 < k1;
    for (int h = 0; h < 2; ++h) {
      const __m512 e = _mm512_loadu_ps(even + 16 * h);
      const __m512 o = odd ? _mm512_loadu_ps(even + plane + 16 * h) : _mm512_setzero_ps();
      const __m512i both = (__m512i)_mm512_cvtne2ps_pbh(o, e);
      _mm512_store_si512(bh + 32 * h, _mm512_permutexvar_epi16(interleave, both));
    }
  }
}

// acc [8][32] (+)= a [pairs][8][2] x b [pairs][32][2]; init: from zero, else from c; then
// store(r, lanes 0-15, lanes 16-31) for each row.
template <class Store>
__attribute__((always_inline)) inline void micro_8x32_rows(int64_t pairs, const uint16_t* a, const uint16_t* b,
                                                           const float* c, bool init, Store store) {
  __m512 acc[8][2];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r)
    for (int h = 0; h < 2; ++h) acc[r][h] = init ? _mm512_setzero_ps() : _mm512_load_ps(c + 32 * r + 16 * h);
  for (int64_t p = 0; p < pairs; ++p) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchPairs * 16), _MM_HINT_T0);
    const __m512bh b0 = as_bh(_mm512_load_si512(b)), b1 = as_bh(_mm512_load_si512(b + 32));
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w;
      __builtin_memcpy(&w, a + 2 * r, 4);
      const __m512bh ar = as_bh(_mm512_set1_epi32(w));
      acc[r][0] = _mm512_dpbf16_ps(acc[r][0], ar, b0);
      acc[r][1] = _mm512_dpbf16_ps(acc[r][1], ar, b1);
    }
    a += 16;
    b += 64;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) store(r, acc[r][0], acc[r][1]);
}

// c [8][32] (+)= a [pairs][8][2] x b [pairs][32][2]; init: from zero.
__attribute__((always_inline)) inline void micro_8x32(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c,
                                                      bool init) {
  micro_8x32_rows(pairs, a, b, c, init, [c](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    _mm512_store_ps(c + 32 * r, lo);
    _mm512_store_ps(c + 32 * r + 16, hi);
  });
}

// The whole K of 8 real rows whose 16-lane halves each land on consecutive dst elements
// (gemm_halves_contiguous_avx512): the tile goes from registers to dst with the epilogue's adds
// in its order (+ bias, + residual, then ReLU), so the bits are those of the panel-buffer path.
// at0/at1: dst index of row oc0's lanes 0 and 16; rows are dst_ch apart. ReLU or none only.
__attribute__((always_inline)) inline void micro_8x32_direct(int64_t pairs, const uint16_t* a, const uint16_t* b,
                                                             const GemmConvGeom& g, const GemmConvArgs& ar, int oc0,
                                                             int64_t at0, int64_t at1) {
  const bool relu = ar.act == Activation::relu;
  micro_8x32_rows(pairs, a, b, nullptr, true, [&](int r, __m512 lo, __m512 hi) __attribute__((always_inline)) {
    const int64_t o = int64_t(r) * g.dst_ch;
    avx512_epilogue::store_row_direct(lo, hi, ar.bias ? ar.bias[oc0 + r] : 0.f, ar.residual, ar.dst, at0 + o, at1 + o,
                                      relu);
  });
}

// Two row blocks (a0, a1) x columns 0-15: c0, c1 [8][32], lanes 0-15 of each row (+)=.
__attribute__((always_inline)) inline void micro_16x16(int64_t pairs, const uint16_t* a0, const uint16_t* a1,
                                                       const uint16_t* b, float* c0, float* c1, bool init) {
  __m512 x[8], y[8];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) {
    x[r] = init ? _mm512_setzero_ps() : _mm512_load_ps(c0 + 32 * r);
    y[r] = init ? _mm512_setzero_ps() : _mm512_load_ps(c1 + 32 * r);
  }
  for (int64_t p = 0; p < pairs; ++p) {
    _mm_prefetch(reinterpret_cast<const char*>(a0 + kPrefetchPairs * 16), _MM_HINT_NTA);
    _mm_prefetch(reinterpret_cast<const char*>(a1 + kPrefetchPairs * 16), _MM_HINT_NTA);
    const __m512bh bv = as_bh(_mm512_load_si512(b));
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w0, w1;
      __builtin_memcpy(&w0, a0 + 2 * r, 4);
      __builtin_memcpy(&w1, a1 + 2 * r, 4);
      x[r] = _mm512_dpbf16_ps(x[r], as_bh(_mm512_set1_epi32(w0)), bv);
      y[r] = _mm512_dpbf16_ps(y[r], as_bh(_mm512_set1_epi32(w1)), bv);
    }
    a0 += 16;
    a1 += 16;
    b += 64;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) {
    _mm512_store_ps(c0 + 32 * r, x[r]);
    _mm512_store_ps(c1 + 32 * r, y[r]);
  }
}

// One row block x columns 0-15 (the odd block of a narrow panel).
__attribute__((always_inline)) inline void micro_8x16(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c,
                                                      bool init) {
  __m512 x[8];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) x[r] = init ? _mm512_setzero_ps() : _mm512_load_ps(c + 32 * r);
  for (int64_t p = 0; p < pairs; ++p) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchPairs * 16), _MM_HINT_T0);
    const __m512bh bv = as_bh(_mm512_load_si512(b));
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w;
      __builtin_memcpy(&w, a + 2 * r, 4);
      x[r] = _mm512_dpbf16_ps(x[r], as_bh(_mm512_set1_epi32(w)), bv);
    }
    a += 16;
    b += 64;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) _mm512_store_ps(c + 32 * r, x[r]);
}

}  // namespace

void gemm_bf16_round_b_pairs(const float* b, int64_t k, uint16_t* bh) { round_b_pairs(b, k, bh); }
void gemm_bf16_micro_8x32(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c) { micro_8x32(pairs, a, b, c, true); }
void gemm_bf16_micro_16x16(int64_t pairs, const uint16_t* a0, const uint16_t* a1, const uint16_t* b, float* c0, float* c1) {
  micro_16x16(pairs, a0, a1, b, c0, c1, true);
}
void gemm_bf16_micro_8x16(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c) { micro_8x16(pairs, a, b, c, true); }

void gemm_conv_bf16_avx512bf16(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float* scratch) {
  const GemmWork work = gemm_work(g, t.count);
  if (work.items() <= 0) return;
  const int64_t k_total = g.k(), pairs_total = gemm_bf16_pairs(k_total);
  const int64_t kc_max = std::min<int64_t>(std::max<int64_t>(k_total, 1), kGemmKc);
  float* bbuf = scratch;                       // [kc_max][32] fp32
  float* cpanel = scratch + kc_max * kGemmNr;  // [blocks][8][32]
  uint16_t* bh = reinterpret_cast<uint16_t*>(scratch + gemm_scratch_floats(g));  // [kc_max/2][32][2]
  const GemmConvArgs ga{a.src, nullptr, a.bias, a.residual, a.dst, a.act};  // the epilogue's view
  // Prefetches as the fp32 engine's (conv2d_avx512.cpp), which matter more here since the
  // multiply takes half as long: the next B chunk (of this panel, or of the next item's panel)
  // a slice per row block, where the fp32 engine measured a gain (strided layers, 1x1 layers on
  // planes of >= 256 pixels), and the next row block's residual lines one block ahead of its
  // epilogue. Without them the residual load was 70% of the epilogue's time and the epilogue
  // 28% of graph/EP/bs8 (perf): the residual was written several layers earlier.
  const bool prefetch = g.stride > 1 || (g.kh * g.kw == 1 && int64_t(g.h) * g.w >= 256);
  GemmSegment seg_buf[2][kGemmNr];
  GemmSegment* segs = seg_buf[0];
  GemmSegment* next_segs = seg_buf[1];
  int nseg = 0;
  int64_t seg_panel = -1, packed_panel = -1;
  ClaimIterator items(t, work.items(), work.panels > 1 ? 1 : 0);
  int64_t item = 0;
  while (items.next(&item)) {
    const int64_t p = work.panel(item);
    const IndexRange rows = work.rows(item);
    if (seg_panel != p) nseg = gemm_panel_segments(g, p * kGemmNr, segs), seg_panel = p;
    const bool dense = gemm_panel_is_dense(g, p * kGemmNr);
    const bool narrow = g.cols() - p * kGemmNr <= kGemmNr / 2;
    const GemmNext next = gemm_next(g, work, items.likely_next(item), p, next_segs);
    const int64_t nblocks = rows.size();
    int64_t half_at[2] = {0, 0};
    const bool direct = !narrow && k_total > 0 && k_total <= kGemmKc &&
                        (a.act == Activation::relu || a.act == Activation::none) &&
                        gemm_halves_contiguous_avx512(g, segs, nseg, half_at);
    if (k_total == 0) {  // a transposed-conv phase no tap reaches: bias only
      std::fill(cpanel, cpanel + rows.size() * kGemmMr * kGemmNr, 0.f);
      gemm_epilogue_f32_avx512(g, ga, segs, nseg, rows.begin, rows.end, cpanel);
      continue;
    }
    for (int64_t k0 = 0; k0 < k_total; k0 += kGemmKc) {
      const int64_t kc = std::min<int64_t>(kGemmKc, k_total - k0), pairs = gemm_bf16_pairs(kc);
      const bool last_chunk = k0 + kc >= k_total;
      if (!(k0 == 0 && kc == k_total && packed_panel == p)) {  // else: whole K, packed by an earlier item
        if (dense) {
          const int64_t plane = int64_t(g.h) * g.w;
          const float* base = a.src + int64_t(segs[0].img) * g.c_in * plane + int64_t(segs[0].oy) * g.w + segs[0].ox0;
          round_b_pairs_dense(base, plane, k0, k0 + kc, bh);
        } else {
          gemm_pack_b_f32_avx512(g, a.src, segs, nseg, dense, k0, k0 + kc, bbuf);
          round_b_pairs(bbuf, kc, bh);
        }
      }
      packed_panel = kc == k_total ? p : -1;
      // What to prefetch: rows [nk0, nk1) of panel (pseg, pn, pdense).
      const GemmSegment* pseg = last_chunk ? next_segs : segs;
      const int pn = last_chunk ? next.nseg : nseg;
      const bool pdense = last_chunk ? next.dense : dense;
      const int64_t nk0 = last_chunk ? 0 : k0 + kc;
      const int64_t nk1 = last_chunk ? (next.new_panel ? std::min<int64_t>(kGemmKc, k_total) : 0)
                                     : std::min<int64_t>(k0 + 2 * kGemmKc, k_total);
      for (int64_t b = rows.begin; b < rows.end;) {
        const uint16_t* ab = a.packed + (b * pairs_total + k0 / 2) * kGemmMr * 2;
        const int64_t i = b - rows.begin;
        float* cb = cpanel + i * kGemmMr * kGemmNr;
        if (last_chunk && a.residual && direct) {  // the next block's 16 lines
          if (b + 1 < rows.end) {
            const int64_t next_ch = (b + 1) * kGemmMr * g.dst_ch;
            for (int r = 0; r < kGemmMr; ++r) {
              _mm_prefetch(reinterpret_cast<const char*>(a.residual + half_at[0] + next_ch + r * g.dst_ch), _MM_HINT_T0);
              _mm_prefetch(reinterpret_cast<const char*>(a.residual + half_at[1] + next_ch + r * g.dst_ch), _MM_HINT_T0);
            }
          }
        } else if (last_chunk && a.residual) {
          if (b == rows.begin) gemm_prefetch_residual(g, ga, segs, nseg, b, std::min<int64_t>(b + 2, rows.end));
          else if (b + 1 < rows.end) gemm_prefetch_residual(g, ga, segs, nseg, b + 1, b + 2);
        }
        int64_t step = 1;
        if (direct && (b + 1) * kGemmMr <= g.c_out) {
          const int64_t ch = b * kGemmMr * g.dst_ch;
          micro_8x32_direct(pairs, ab, bh, g, ga, int(b) * kGemmMr, half_at[0] + ch, half_at[1] + ch);
          b += step;
          if (prefetch && nk1 > nk0 && i % 4 == 0)
            gemm_prefetch_b(g, a.src, pseg, pn, pdense, nk0 + (nk1 - nk0) * i / nblocks,
                            nk0 + (nk1 - nk0) * std::min<int64_t>(i + 4, nblocks) / nblocks);
          continue;
        }
        if (!narrow) micro_8x32(pairs, ab, bh, cb, k0 == 0);
        else if (b + 1 < rows.end) {
          micro_16x16(pairs, ab, ab + pairs_total * kGemmMr * 2, bh, cb, cb + kGemmMr * kGemmNr, k0 == 0);
          step = 2;
        } else micro_8x16(pairs, ab, bh, cb, k0 == 0);
        if (last_chunk) gemm_epilogue_f32_avx512(g, ga, segs, nseg, b, b + step, cb);
        if (prefetch && nk1 > nk0 && i % 4 == 0)  // slices of 4 blocks (i is even when step is 2)
          gemm_prefetch_b(g, a.src, pseg, pn, pdense, nk0 + (nk1 - nk0) * i / nblocks,
                          nk0 + (nk1 - nk0) * std::min<int64_t>(i + 4, nblocks) / nblocks);
        b += step;
      }
    }
    if (next.new_panel) std::swap(segs, next_segs), nseg = next.nseg, seg_panel = next.panel;
  }
}

}  // namespace m2d

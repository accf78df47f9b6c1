// The AVX-512 8x32 GEMM microkernel shared by the implicit-GEMM convolution engine
// (conv2d_avx512.cpp) and the Winograd engine (kernels/winograd/winograd_avx512.cpp). Include
// only from files compiled with AVX-512 flags (the *_avx512.cpp files of kernels/).
#pragma once

#include <immintrin.h>

#include <cstdint>

namespace m2d {
namespace avx512_micro {

constexpr int kMr = 8, kNr = 32;  // equal to kGemmMr / kGemmNr (conv2d_pack.h), which include this

// A is read once per panel in memory order (row block after row block, whole K): prefetch it this
// many floats (4 KiB, ~128 k steps, ~1000 cycles) ahead, so batch-1 layers stream their cold
// weights from DRAM (2 KiB measured 3-4% slower on graph/EP/bs1 and bs8, 8 KiB no better).
// Running past the end of A only prefetches (no fault, no effect on results).
// Non-temporal (prefetchnta): at batch 1 E streams ~94 MB of weights per phrase, which as
// ordinary lines flush L3 three times over; marked non-temporal they leave L3 to what the next
// phrase reads again, P's 16 MB of weights (kernels/linear keeps ordinary prefetches) and the
// activations. graph/EP/bs1 -4.7% (5 alternating pairs, 5/5 faster); bs8, bs32, D1/bs8 and the
// per-layer figures unchanged, the multi-panel layers (which re-read A per panel) included.
constexpr int kPrefetchA = 1024;
constexpr auto kPrefetchAHint = _MM_HINT_NTA;

// The 8x32 tile's k loop: acc = c_init (or zero when null) + a [kc][8] x b [kc][32], then
// out(c0a, c0b, ..., c7b) with row r's lanes 0-15 / 16-31. 16 zmm accumulators, per k 2 loads of
// B and 8 broadcasts. Everything inlines, so out must not call anything (a call would make gcc
// keep the accumulators on the stack for the whole loop: every zmm is caller-saved).
// The tiles' 8 rows, unrolled by the preprocessor: M(0) M(1) ... M(7). Each kernel below defines
// its per-row step (M2D_FMA, M2D_LOAD, M2D_STORE) and expands it with this, so the accumulators
// stay named registers (x0..x7) that the compiler keeps in zmm without an array to spill.
#define M2D_ROWS8(M) M(0) M(1) M(2) M(3) M(4) M(5) M(6) M(7)
// Row r of a 16-lane tile: acc<r> += broadcast(a[r]) * bv (micro_16x16_then, micro_8x16_then).
#define M2D_FMA_ROW(acc, a, bv, r) acc##r = _mm512_fmadd_ps(_mm512_set1_ps((a)[r]), bv, acc##r);

template <class Out>
__attribute__((always_inline)) inline void micro_8x32_then(int64_t kc, const float* a, const float* b,
                                                           const float* c_init, Out&& out) {
  __m512 c0a, c0b, c1a, c1b, c2a, c2b, c3a, c3b, c4a, c4b, c5a, c5b, c6a, c6b, c7a, c7b;
  if (!c_init) {
    c0a = c0b = c1a = c1b = c2a = c2b = c3a = c3b = _mm512_setzero_ps();
    c4a = c4b = c5a = c5b = c6a = c6b = c7a = c7b = _mm512_setzero_ps();
  } else {
#define M2D_LOAD(r) c##r##a = _mm512_load_ps(c_init + 32 * r); c##r##b = _mm512_load_ps(c_init + 32 * r + 16);
    M2D_ROWS8(M2D_LOAD)
#undef M2D_LOAD
  }
  for (int64_t k = 0; k < kc; ++k) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchA), kPrefetchAHint);
    const __m512 b0 = _mm512_load_ps(b), b1 = _mm512_load_ps(b + 16);
#define M2D_FMA(r)                                 \
  {                                                \
    const __m512 ar = _mm512_set1_ps(a[r]);        \
    c##r##a = _mm512_fmadd_ps(ar, b0, c##r##a);    \
    c##r##b = _mm512_fmadd_ps(ar, b1, c##r##b);    \
  }
    M2D_ROWS8(M2D_FMA)
#undef M2D_FMA
    a += kMr;
    b += kNr;
  }
  out(c0a, c0b, c1a, c1b, c2a, c2b, c3a, c3b, c4a, c4b, c5a, c5b, c6a, c6b, c7a, c7b);
}

// micro_8x32_then from zero with the tile handed to row(r, lanes 0-15, lanes 16-31) for r = 0..7,
// in row order (the direct-store engines' epilogues). row must inline and call nothing
// (micro_8x32_then).
template <class Row>
__attribute__((always_inline)) inline void micro_8x32_rows(int64_t kc, const float* a, const float* b, Row&& row) {
  micro_8x32_then(kc, a, b, nullptr,
                  [&](__m512 c0a, __m512 c0b, __m512 c1a, __m512 c1b, __m512 c2a, __m512 c2b, __m512 c3a, __m512 c3b,
                      __m512 c4a, __m512 c4b, __m512 c5a, __m512 c5b, __m512 c6a, __m512 c6b, __m512 c7a, __m512 c7b) {
                    row(0, c0a, c0b); row(1, c1a, c1b); row(2, c2a, c2b); row(3, c3a, c3b);
                    row(4, c4a, c4b); row(5, c5a, c5b); row(6, c6a, c6b); row(7, c7a, c7b);
                  });
}

// c [8][32] += a [kc][8] x b [kc][32]; init: c starts from zero instead of its contents.
inline void micro_8x32(int64_t kc, const float* a, const float* b, float* c, bool init) {
  micro_8x32_then(kc, a, b, init ? nullptr : c,
                  [c](__m512 c0a, __m512 c0b, __m512 c1a, __m512 c1b, __m512 c2a, __m512 c2b, __m512 c3a, __m512 c3b,
                      __m512 c4a, __m512 c4b, __m512 c5a, __m512 c5b, __m512 c6a, __m512 c6b, __m512 c7a, __m512 c7b) {
#define M2D_STORE(r) _mm512_store_ps(c + 32 * r, c##r##a); _mm512_store_ps(c + 32 * r + 16, c##r##b);
                    M2D_ROWS8(M2D_STORE)
#undef M2D_STORE
                  });
}

// A narrow panel (<= 16 columns: batch-1 4x4 layers, tails) runs row blocks in pairs
// (micro_16x16: one B load per 16 FMAs) only from this K up; below it one block at a time
// (micro_8x16), so A is one sequential stream. Two streams of <= 32 KiB that restart at every
// pair are what the prefetchers keep up with worst: from DRAM, 1 thread, K = 256 / 512 / 1024:
// pairs 115 / 114 / 160 GFLOP/s, single blocks 181 / 183 / 184; at K = 4608 pairs 178, single
// 140-150 (B, 576 KiB, then comes from L2 for every 8 FMAs). Same sums in the same order.
// (The Winograd engine keeps pairs: its 16 small GEMMs per block re-read V from L2, and single
// blocks measured 5-15% slower on E.s2.conv2 at batch 1.)
constexpr int64_t kNarrowPairMinK = 2048;
inline bool narrow_pairs(int64_t kc) { return kc >= kNarrowPairMinK; }

// The narrow panel (<= 16 columns: batch-1 4x4 layers, tails): rows of two row blocks x the first
// 16 columns, then out(x0..x7, y0..y7) with row r of block 0 / block 1 (lanes = columns 0-15).
// 16 accumulators, 1 load of B and 16 broadcasts per k, the same per-output summation order as
// micro_8x32 (bit-equal). Everything inlines; out must not call anything (micro_8x32_then).
// B rows are b_stride floats apart (kNr in a packed panel; a layer's src plane when B is read in
// place); MaskedB: each row is read with b_mask (lanes past the columns may lie past src's end).
template <bool MaskedB = false, class Out>
__attribute__((always_inline)) inline void micro_16x16_then(int64_t kc, const float* a0, const float* a1,
                                                            const float* b, int64_t b_stride, __mmask16 b_mask,
                                                            const float* c0_init, const float* c1_init, Out&& out) {
  __m512 x0, x1, x2, x3, x4, x5, x6, x7, y0, y1, y2, y3, y4, y5, y6, y7;
  if (!c0_init) {
    x0 = x1 = x2 = x3 = x4 = x5 = x6 = x7 = _mm512_setzero_ps();
    y0 = y1 = y2 = y3 = y4 = y5 = y6 = y7 = _mm512_setzero_ps();
  } else {
#define M2D_LOAD(r) x##r = _mm512_load_ps(c0_init + 32 * r); y##r = _mm512_load_ps(c1_init + 32 * r);
    M2D_ROWS8(M2D_LOAD)
#undef M2D_LOAD
  }
  for (int64_t k = 0; k < kc; ++k) {
    _mm_prefetch(reinterpret_cast<const char*>(a0 + kPrefetchA), kPrefetchAHint);
    _mm_prefetch(reinterpret_cast<const char*>(a1 + kPrefetchA), kPrefetchAHint);
    const __m512 bv = MaskedB ? _mm512_maskz_loadu_ps(b_mask, b) : _mm512_load_ps(b);
#define M2D_FMA(r) M2D_FMA_ROW(x, a0, bv, r) M2D_FMA_ROW(y, a1, bv, r)
    M2D_ROWS8(M2D_FMA)
#undef M2D_FMA
    a0 += kMr;
    a1 += kMr;
    b += b_stride;
  }
  out(x0, x1, x2, x3, x4, x5, x6, x7, y0, y1, y2, y3, y4, y5, y6, y7);
}

// c0/c1 [8][32]: lanes 0-15 of each row (+)= two row blocks x 16 columns (16-31 untouched).
inline void micro_16x16(int64_t kc, const float* a0, const float* a1, const float* b, float* c0, float* c1, bool init) {
  micro_16x16_then(kc, a0, a1, b, kNr, 0xffff, init ? nullptr : c0, init ? nullptr : c1,
                   [c0, c1](__m512 x0, __m512 x1, __m512 x2, __m512 x3, __m512 x4, __m512 x5, __m512 x6, __m512 x7,
                            __m512 y0, __m512 y1, __m512 y2, __m512 y3, __m512 y4, __m512 y5, __m512 y6, __m512 y7) {
#define M2D_STORE(r) _mm512_store_ps(c0 + 32 * r, x##r); _mm512_store_ps(c1 + 32 * r, y##r);
                     M2D_ROWS8(M2D_STORE)
#undef M2D_STORE
                   });
}

// One row block x 16 columns (below kNarrowPairMinK, and the odd block left over by pairs): 8
// accumulators, then out(x0..x7). B as in micro_16x16_then.
template <bool MaskedB = false, class Out>
__attribute__((always_inline)) inline void micro_8x16_then(int64_t kc, const float* a, const float* b,
                                                           int64_t b_stride, __mmask16 b_mask, const float* c_init,
                                                           Out&& out) {
  __m512 x0, x1, x2, x3, x4, x5, x6, x7;
  if (!c_init) {
    x0 = x1 = x2 = x3 = x4 = x5 = x6 = x7 = _mm512_setzero_ps();
  } else {
#define M2D_LOAD(r) x##r = _mm512_load_ps(c_init + 32 * r);
    M2D_ROWS8(M2D_LOAD)
#undef M2D_LOAD
  }
  for (int64_t k = 0; k < kc; ++k) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchA), kPrefetchAHint);
    const __m512 bv = MaskedB ? _mm512_maskz_loadu_ps(b_mask, b) : _mm512_load_ps(b);
#define M2D_FMA(r) M2D_FMA_ROW(x, a, bv, r)
    M2D_ROWS8(M2D_FMA)
#undef M2D_FMA
    a += kMr;
    b += b_stride;
  }
  out(x0, x1, x2, x3, x4, x5, x6, x7);
}

inline void micro_8x16(int64_t kc, const float* a, const float* b, float* c, bool init) {
  micro_8x16_then(kc, a, b, kNr, 0xffff, init ? nullptr : c,
                  [c](__m512 x0, __m512 x1, __m512 x2, __m512 x3, __m512 x4, __m512 x5, __m512 x6, __m512 x7) {
#define M2D_STORE(r) _mm512_store_ps(c + 32 * r, x##r);
                    M2D_ROWS8(M2D_STORE)
#undef M2D_STORE
                  });
}

}  // namespace avx512_micro
}  // namespace m2d

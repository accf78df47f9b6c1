// The int8 implicit-GEMM engine and linear panels, AVX-512 VNNI. Geometry, im2col and epilogue
// are the fp32 AVX-512 engine's (kernels/conv2d/conv2d_avx512.cpp): a panel's B chunk is packed
// in fp32, then quantised to u8 quads [kc/4][32 columns][4] (per 16 columns: 4 rows scaled,
// clamped, rounded and or-ed into one zmm of bytes), and each 8x32 tile is the k loop of vpdpbusd
// over quads: per quad 2 loads of B, 8 broadcasts of a weight quad (32 bits), 16 vpdpbusd = 1024
// multiply-adds, four times the fp32 tile's per instruction. On the last K chunk the tile leaves
// the registers dequantised (minus the zero point's compensation, times dequant[oc]) into the
// fp32 tile the fp32 epilogue reads.
// Narrow panels (<= 16 columns: the 4x4 layers at batch 1) take two row blocks x 16 columns, so
// they keep 16 independent accumulators. Tails: zero rows of A past c_out, zero weights past K
// (the B bytes there are zeros), masked lanes in the epilogue, as in the fp32 engine.
// Checked against gemm_conv_int8_scalar / linear_int8_panels_scalar (bit-exact without sigmoid)
// and against the fp32 references (tests/kernels/test_gemm_int8.cpp).
#include <immintrin.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/softmax/vexp_avx512.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

// The dequantising multiply, kept a separate rounding: GCC contracts a plain _mm512_mul_ps and the
// following add into an FMA, which the scalar twin (no contraction) would not match.
inline __m512 mul_rounded(__m512 a, __m512 b) { return _mm512_mul_round_ps(a, b, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }

// A is streamed once per panel: prefetch it 4 KiB ahead, non-temporal, as the other engines do.
constexpr int kPrefetchQuads = 128;  // 128 quads x 8 channels x 4 bytes = 4 KiB

// 16 floats -> 16 u8 in the low byte of each s32 lane (int8_quantize_u8, vectorised).
inline __m512i quantize16(__m512 x, __m512 inv, __m512 lo, __m512 hi, __m512i zp) {
  __m512 t = _mm512_mul_ps(x, inv);
  t = _mm512_max_ps(t, lo);  // a NaN t gives lo (vmaxps returns the second operand)
  t = _mm512_min_ps(t, hi);
  return _mm512_add_epi32(_mm512_cvtps_epi32(t), zp);
}

// B rows [0, kc) of 32 floats each, `stride` floats apart -> bq [ceil(kc/4)][32][4] u8 (rows past
// kc: zero bytes). The rows are the fp32 im2col chunk (stride 32) or, for a dense 1x1 panel
// (gemm_panel_is_dense), the source itself: 32 consecutive floats of each channel's plane from the
// panel's first pixel (stride h * w), quantised without the fp32 copy (the same bytes).
void quantize_b_quads(const float* rows, int64_t stride, int64_t kc, float inv_scale, int zero_point, uint8_t* bq) {
  const __m512 inv = _mm512_set1_ps(inv_scale), lo = _mm512_set1_ps(float(-zero_point));
  const __m512 hi = _mm512_set1_ps(float(255 - zero_point));
  const __m512i zp = _mm512_set1_epi32(zero_point);
  for (int64_t k = 0; k < kc; k += kInt8Quad, rows += kInt8Quad * stride, bq += kInt8Quad * kGemmNr)
    for (int h = 0; h < 2; ++h) {
      __m512i v = _mm512_setzero_si512();
      for (int j = 0; j < kInt8Quad && k + j < kc; ++j) {
        const __m512i q = quantize16(_mm512_loadu_ps(rows + j * stride + 16 * h), inv, lo, hi, zp);
        v = _mm512_or_si512(v, _mm512_slli_epi32(q, 8 * j));
      }
      _mm512_store_si512(bq + 64 * h, v);
    }
}

// A row block's dequantisation: per channel zp * w_sum and dequant (zeros past c_out).
struct BlockScale {
  int32_t comp[kGemmMr];
  float dq[kGemmMr];
};

// The tile's row r leaves the registers as fp32 (float(acc - comp) * dq) on the last K chunk, as
// s32 partial sums otherwise.
__attribute__((always_inline)) inline void store_row(__m512i acc, const BlockScale* sc, int r, void* at) {
  if (!sc) return _mm512_store_si512(at, acc);
  const __m512 v = _mm512_cvtepi32_ps(_mm512_sub_epi32(acc, _mm512_set1_epi32(sc->comp[r])));
  _mm512_store_ps(static_cast<float*>(at), mul_rounded(v, _mm512_set1_ps(sc->dq[r])));
}

// c [8][32] s32 (+)= a [quads][8][4] x b [quads][32][4]; init: from zero; sc: dequantise (fp32 out).
__attribute__((always_inline)) inline void micro_8x32(int64_t quads, const int8_t* a, const uint8_t* b, int32_t* c,
                                                      bool init, const BlockScale* sc) {
  __m512i acc[8][2];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r)
    for (int h = 0; h < 2; ++h) acc[r][h] = init ? _mm512_setzero_si512() : _mm512_load_si512(c + 32 * r + 16 * h);
  for (int64_t q = 0; q < quads; ++q) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchQuads * 32), _MM_HINT_NTA);
    const __m512i b0 = _mm512_load_si512(b), b1 = _mm512_load_si512(b + 64);
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w;
      __builtin_memcpy(&w, a + 4 * r, 4);
      const __m512i ar = _mm512_set1_epi32(w);
      acc[r][0] = _mm512_dpbusd_epi32(acc[r][0], b0, ar);
      acc[r][1] = _mm512_dpbusd_epi32(acc[r][1], b1, ar);
    }
    a += 32;
    b += 128;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r)
    for (int h = 0; h < 2; ++h) store_row(acc[r][h], sc, r, c + 32 * r + 16 * h);
}

// Two row blocks (a0, a1) x columns 0-15: c0, c1 [8][32], lanes 0-15 of each row (+)=.
__attribute__((always_inline)) inline void micro_16x16(int64_t quads, const int8_t* a0, const int8_t* a1,
                                                       const uint8_t* b, int32_t* c0, int32_t* c1, bool init,
                                                       const BlockScale* sc0, const BlockScale* sc1) {
  __m512i x[8], y[8];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) {
    x[r] = init ? _mm512_setzero_si512() : _mm512_load_si512(c0 + 32 * r);
    y[r] = init ? _mm512_setzero_si512() : _mm512_load_si512(c1 + 32 * r);
  }
  for (int64_t q = 0; q < quads; ++q) {
    _mm_prefetch(reinterpret_cast<const char*>(a0 + kPrefetchQuads * 32), _MM_HINT_NTA);
    _mm_prefetch(reinterpret_cast<const char*>(a1 + kPrefetchQuads * 32), _MM_HINT_NTA);
    const __m512i bv = _mm512_load_si512(b);
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w0, w1;
      __builtin_memcpy(&w0, a0 + 4 * r, 4);
      __builtin_memcpy(&w1, a1 + 4 * r, 4);
      x[r] = _mm512_dpbusd_epi32(x[r], bv, _mm512_set1_epi32(w0));
      y[r] = _mm512_dpbusd_epi32(y[r], bv, _mm512_set1_epi32(w1));
    }
    a0 += 32;
    a1 += 32;
    b += 128;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) {
    store_row(x[r], sc0, r, c0 + 32 * r);
    store_row(y[r], sc1, r, c1 + 32 * r);
  }
}

// One row block x columns 0-15 (the odd block of a narrow panel).
__attribute__((always_inline)) inline void micro_8x16(int64_t quads, const int8_t* a, const uint8_t* b, int32_t* c,
                                                      bool init, const BlockScale* sc) {
  __m512i x[8];
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) x[r] = init ? _mm512_setzero_si512() : _mm512_load_si512(c + 32 * r);
  for (int64_t q = 0; q < quads; ++q) {
    _mm_prefetch(reinterpret_cast<const char*>(a + kPrefetchQuads * 32), _MM_HINT_NTA);
    const __m512i bv = _mm512_load_si512(b);
#pragma GCC unroll 8
    for (int r = 0; r < 8; ++r) {
      int32_t w;
      __builtin_memcpy(&w, a + 4 * r, 4);
      x[r] = _mm512_dpbusd_epi32(x[r], bv, _mm512_set1_epi32(w));
    }
    a += 32;
    b += 128;
  }
#pragma GCC unroll 8
  for (int r = 0; r < 8; ++r) store_row(x[r], sc, r, c + 32 * r);
}

BlockScale block_scale(const GemmConvGeom& g, const GemmInt8Args& a, int64_t block) {
  BlockScale sc{};
  for (int r = 0; r < kGemmMr; ++r) {
    const int64_t oc = block * kGemmMr + r;
    if (oc >= g.c_out) break;
    sc.comp[r] = a.src_zero_point * a.w_sum[oc];
    sc.dq[r] = a.dequant[oc];
  }
  return sc;
}

}  // namespace

void gemm_conv_int8_avx512vnni(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float* scratch) {
  const GemmWork work = gemm_work(g, t.count);
  if (work.items() <= 0) return;
  const int64_t k_total = g.k(), quads_total = gemm_int8_quads(k_total);
  const int64_t kc_max = std::min<int64_t>(std::max<int64_t>(k_total, 1), kGemmKc);
  float* bbuf = scratch;                       // [kc_max][32] fp32
  float* cpanel = scratch + kc_max * kGemmNr;  // [blocks][8][32], s32 then fp32
  uint8_t* bq = reinterpret_cast<uint8_t*>(scratch + gemm_scratch_floats(g));  // [kc_max/4][32][4]
  const GemmConvArgs ga{a.src, nullptr, a.bias, a.residual, a.dst, a.act};  // the epilogue's view
  GemmSegment segs[kGemmNr], next_segs[kGemmNr];
  int nseg = 0;
  int64_t seg_panel = -1, packed_panel = -1;
  // Prefetch as the fp32 engine does (conv2d_avx512.cpp): the next panel's B during this item's
  // last chunk, where its 4 KiB-strided src rows defeat the hardware prefetcher (strided layers,
  // 1x1 layers on planes of >= 256 pixels), and the next row block's residual lines.
  const bool prefetch = g.stride > 1 || (g.kh * g.kw == 1 && int64_t(g.h) * g.w >= 256);
  ClaimIterator items(t, work.items(), work.panels > 1 ? 1 : 0);
  int64_t item = 0;
  while (items.next(&item)) {
    const int64_t p = work.panel(item);
    const IndexRange rows = work.rows(item);
    if (seg_panel != p) nseg = gemm_panel_segments(g, p * kGemmNr, segs), seg_panel = p;
    const GemmNext next = prefetch ? gemm_next(g, work, items.likely_next(item), p, next_segs) : GemmNext{};
    const int64_t next_k = next.new_panel ? std::min<int64_t>(kGemmKc, k_total) : 0, nblocks = rows.size();
    const bool dense = gemm_panel_is_dense(g, p * kGemmNr);
    const bool narrow = g.cols() - p * kGemmNr <= kGemmNr / 2;
    if (k_total == 0) {  // a transposed-conv phase no tap reaches: bias only
      std::fill(cpanel, cpanel + rows.size() * kGemmMr * kGemmNr, 0.f);
      gemm_epilogue_f32_avx512(g, ga, segs, nseg, rows.begin, rows.end, cpanel);
      continue;
    }
    // kGemmKc is a multiple of 4: every chunk but the last is whole quads.
    for (int64_t k0 = 0; k0 < k_total; k0 += kGemmKc) {
      const int64_t kc = std::min<int64_t>(kGemmKc, k_total - k0), quads = gemm_int8_quads(kc);
      const bool last_chunk = k0 + kc >= k_total;
      if (!(k0 == 0 && kc == k_total && packed_panel == p)) {  // else: whole K, packed by an earlier item
        if (dense) {
          const int64_t plane = int64_t(g.h) * g.w, col0 = p * kGemmNr;
          const float* at = a.src + (col0 / plane * g.c_in + k0) * plane + col0 % plane;
          quantize_b_quads(at, plane, kc, a.src_inv_scale, a.src_zero_point, bq);
        } else {
          gemm_pack_b_f32_avx512(g, a.src, segs, nseg, dense, k0, k0 + kc, bbuf);
          quantize_b_quads(bbuf, kGemmNr, kc, a.src_inv_scale, a.src_zero_point, bq);
        }
      }
      packed_panel = kc == k_total ? p : -1;
      for (int64_t b = rows.begin; b < rows.end;) {
        const int8_t* ab = a.packed + (b * quads_total + k0 / kInt8Quad) * kGemmMr * kInt8Quad;
        float* cb = cpanel + (b - rows.begin) * kGemmMr * kGemmNr;
        int32_t* ci = reinterpret_cast<int32_t*>(cb);
        int64_t step = 1;
        if (last_chunk && a.residual) gemm_prefetch_residual(g, ga, segs, nseg, b + 1, std::min(b + 3, rows.end));
        const BlockScale sc0 = block_scale(g, a, b), sc1 = block_scale(g, a, b + 1);
        const BlockScale* s0 = last_chunk ? &sc0 : nullptr;
        const BlockScale* s1 = last_chunk ? &sc1 : nullptr;
        if (!narrow) micro_8x32(quads, ab, bq, ci, k0 == 0, s0);
        else if (b + 1 < rows.end) {
          micro_16x16(quads, ab, ab + quads_total * kGemmMr * kInt8Quad, bq, ci, ci + kGemmMr * kGemmNr, k0 == 0, s0, s1);
          step = 2;
        } else micro_8x16(quads, ab, bq, ci, k0 == 0, s0);
        if (last_chunk) gemm_epilogue_f32_avx512(g, ga, segs, nseg, b, b + step, cb);
        const int64_t i = b - rows.begin;
        if (last_chunk && next_k > 0 && i % 4 == 0)  // slices of 4 blocks of the next panel's first chunk
          gemm_prefetch_b(g, a.src, next_segs, next.nseg, next.dense, next_k * i / nblocks,
                          next_k * std::min<int64_t>(i + 4, nblocks) / nblocks);
        b += step;
      }
    }
  }
}

// ---- linear ---------------------------------------------------------------------------------
namespace {

// Rows [r0, r0 + rows) of src -> xq [rows][quads] u8 quads (32 bits each; zero bytes past in).
void quantize_rows(const LinearShape& s, const LinearInt8Args& a, int r0, int rows, uint32_t* xq) {
  const int64_t quads = gemm_int8_quads(s.in);
  const __m512 inv = _mm512_set1_ps(a.src_inv_scale), lo = _mm512_set1_ps(float(-a.src_zero_point));
  const __m512 hi = _mm512_set1_ps(float(255 - a.src_zero_point));
  const __m512i zp = _mm512_set1_epi32(a.src_zero_point);
  for (int r = 0; r < rows; ++r) {
    const float* x = a.src + int64_t(r0 + r) * s.in;
    uint8_t* dst = reinterpret_cast<uint8_t*>(xq + int64_t(r) * quads);
    int64_t i = 0;
    for (; i + 16 <= s.in; i += 16) _mm512_mask_cvtusepi32_storeu_epi8(dst + i, 0xffff, quantize16(_mm512_loadu_ps(x + i), inv, lo, hi, zp));
    for (; i < quads * kInt8Quad; ++i) dst[i] = i < s.in ? int8_quantize_u8(x[i], a.src_inv_scale, a.src_zero_point) : 0;
  }
}

constexpr int64_t kPrefetchLinearQuads = 32;  // 32 quads x 128 B = 4 KiB ahead

template <int R>
void tile(const LinearShape& s, const LinearInt8Args& a, int64_t p, int r0, const uint32_t* xq) {
  const int64_t quads = gemm_int8_quads(s.in);
  const int8_t* w = a.packed + p * quads * kLinearNr * kInt8Quad;
  __m512i acc[R][2];
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_si512();
  for (int64_t j = 0; j < quads; ++j, w += kInt8Quad * kLinearNr) {
    _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetchLinearQuads * kInt8Quad * kLinearNr), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetchLinearQuads * kInt8Quad * kLinearNr + 64), _MM_HINT_T0);
    const __m512i w0 = _mm512_loadu_si512(w), w1 = _mm512_loadu_si512(w + 64);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512i xr = _mm512_set1_epi32(int(xq[int64_t(r) * quads + j]));
      acc[r][0] = _mm512_dpbusd_epi32(acc[r][0], xr, w0);
      acc[r][1] = _mm512_dpbusd_epi32(acc[r][1], xr, w1);
    }
  }
  for (int h = 0; h < 2; ++h) {
    const int64_t o = p * kLinearNr + 16 * h;
    if (o >= s.out) break;
    const int left = int(s.out - o);
    const __mmask16 m = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const __m512 bias = a.bias ? _mm512_maskz_loadu_ps(m, a.bias + o) : _mm512_setzero_ps();
    const __m512i comp = _mm512_mullo_epi32(_mm512_maskz_loadu_epi32(m, a.w_sum + o), _mm512_set1_epi32(a.src_zero_point));
    const __m512 dq = _mm512_maskz_loadu_ps(m, a.dequant + o);
    for (int r = 0; r < R; ++r) {
      __m512 v = mul_rounded(_mm512_cvtepi32_ps(_mm512_sub_epi32(acc[r][h], comp)), dq);
      v = _mm512_add_ps(v, bias);
      const int64_t at = int64_t(r0 + r) * s.out + o;
      if (a.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, a.residual + at));
      if (a.act == Activation::relu) v = _mm512_max_ps(v, _mm512_setzero_ps());
      else if (a.act == Activation::sigmoid) v = vmath512::sigmoid(v);
      _mm512_mask_storeu_ps(a.dst + at, m, v);
    }
  }
}

void run_tile(const LinearShape& s, const LinearInt8Args& a, int64_t p, int r0, const uint32_t* xq) {
  switch (s.n - r0 >= kLinearMr ? kLinearMr : s.n - r0) {
    case 1: tile<1>(s, a, p, r0, xq); break;
    case 2: tile<2>(s, a, p, r0, xq); break;
    case 3: tile<3>(s, a, p, r0, xq); break;
    case 4: tile<4>(s, a, p, r0, xq); break;
    case 5: tile<5>(s, a, p, r0, xq); break;
    case 6: tile<6>(s, a, p, r0, xq); break;
    case 7: tile<7>(s, a, p, r0, xq); break;
    default: tile<8>(s, a, p, r0, xq); break;
  }
}

}  // namespace

void linear_int8_panels_avx512vnni(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float* scratch) {
  uint32_t* xq = reinterpret_cast<uint32_t*>(scratch);  // [8][quads]
  ClaimIterator panels(t, (s.out + kLinearNr - 1) / kLinearNr, kLinearLeave);
  const bool one_block = s.n <= kLinearMr;  // the graph's case: quantise the rows once
  bool quantized = false;
  for (int64_t p = 0; panels.next(&p);)
    for (int r0 = 0; r0 < s.n; r0 += kLinearMr) {
      if (!one_block || !quantized) quantize_rows(s, a, r0, std::min(kLinearMr, s.n - r0), xq), quantized = true;
      run_tile(s, a, p, r0, xq);
    }
}

}  // namespace m2d

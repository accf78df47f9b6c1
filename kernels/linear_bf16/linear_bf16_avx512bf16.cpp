// bf16 linear over packed column panels, AVX-512 BF16. Tile: R batch rows (1..8) x 32 features =
// 2R zmm accumulators; per pair of inputs 2 loads of the panel (64 bf16) and R broadcasts of a
// row's bf16 pair (32 bits) from the rounded copy in scratch. Batch 1 streams half the bytes of
// the fp32 panels. The column tail is a masked store; padded columns are zeros.
// Checked against linear_bf16_panels_scalar, bit for bit without sigmoid
// (tests/kernels/test_gemm_bf16.cpp).
#include <immintrin.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/linear_bf16/linear_bf16.h"
#include "kernels/softmax/vexp_avx512.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

inline __m512bh as_bh(__m512i v) { return (__m512bh)v; }

// Rows [r0, r0 + rows) of src -> xh [rows][pairs] bf16 pairs (32 bits each; an odd in gets a zero).
void round_rows(const LinearShape& s, const float* src, int r0, int rows, uint32_t* xh) {
  const int64_t pairs = gemm_bf16_pairs(s.in);
  for (int r = 0; r < rows; ++r) {
    const float* x = src + int64_t(r0 + r) * s.in;
    uint32_t* dst = xh + int64_t(r) * pairs;
    int64_t i = 0;
    for (; i + 32 <= s.in; i += 32) {  // 32 inputs -> 16 pairs: [x0 x1] [x2 x3] ...
      const __m512 lo = _mm512_loadu_ps(x + i), hi = _mm512_loadu_ps(x + i + 16);
      _mm512_storeu_si512(dst + i / 2, (__m512i)_mm512_cvtne2ps_pbh(hi, lo));
    }
    for (; i < s.in; i += 2) {
      const uint32_t e0 = bf16_round(x[i]), e1 = i + 1 < s.in ? bf16_round(x[i + 1]) : 0u;
      dst[i / 2] = e0 | (e1 << 16);
    }
  }
}

constexpr int64_t kPrefetchPairs = 32;  // 32 pairs x 128 B = 4 KiB ahead, as the fp32 panels

template <int R>
void tile(const LinearShape& s, const LinearBf16Args& a, int64_t p, int r0, const uint32_t* xh) {
  const int64_t pairs = gemm_bf16_pairs(s.in);
  const uint16_t* w = a.packed + p * pairs * kLinearNr * 2;
  __m512 acc[R][2];
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_ps();
  for (int64_t j = 0; j < pairs; ++j, w += 2 * kLinearNr) {
    _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetchPairs * 2 * kLinearNr), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(w + kPrefetchPairs * 2 * kLinearNr + 32), _MM_HINT_T0);
    const __m512bh w0 = as_bh(_mm512_loadu_si512(w)), w1 = as_bh(_mm512_loadu_si512(w + 32));
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512bh xr = as_bh(_mm512_set1_epi32(int(xh[int64_t(r) * pairs + j])));
      acc[r][0] = _mm512_dpbf16_ps(acc[r][0], xr, w0);
      acc[r][1] = _mm512_dpbf16_ps(acc[r][1], xr, w1);
    }
  }
  for (int h = 0; h < 2; ++h) {
    const int64_t o = p * kLinearNr + 16 * h;
    if (o >= s.out) break;
    const int left = int(s.out - o);
    const __mmask16 m = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const __m512 bias = a.bias ? _mm512_maskz_loadu_ps(m, a.bias + o) : _mm512_setzero_ps();
    for (int r = 0; r < R; ++r) {
      __m512 v = _mm512_add_ps(acc[r][h], bias);
      const int64_t at = int64_t(r0 + r) * s.out + o;
      if (a.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, a.residual + at));
      if (a.act == Activation::relu) v = _mm512_max_ps(v, _mm512_setzero_ps());
      else if (a.act == Activation::sigmoid) v = vmath512::sigmoid(v);
      _mm512_mask_storeu_ps(a.dst + at, m, v);
    }
  }
}

void run_tile(const LinearShape& s, const LinearBf16Args& a, int64_t p, int r0, const uint32_t* xh) {
  switch (s.n - r0 >= kLinearMr ? kLinearMr : s.n - r0) {
    case 1: tile<1>(s, a, p, r0, xh); break;
    case 2: tile<2>(s, a, p, r0, xh); break;
    case 3: tile<3>(s, a, p, r0, xh); break;
    case 4: tile<4>(s, a, p, r0, xh); break;
    case 5: tile<5>(s, a, p, r0, xh); break;
    case 6: tile<6>(s, a, p, r0, xh); break;
    case 7: tile<7>(s, a, p, r0, xh); break;
    default: tile<8>(s, a, p, r0, xh); break;
  }
}

}  // namespace

void linear_bf16_panels_avx512bf16(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float* scratch) {
  uint32_t* xh = reinterpret_cast<uint32_t*>(scratch);  // [8][pairs]
  ClaimIterator panels(t, (s.out + kLinearNr - 1) / kLinearNr, kLinearLeave);
  const bool one_block = s.n <= kLinearMr;  // the graph's case: round the rows once
  bool rounded = false;
  for (int64_t p = 0; panels.next(&p);)
    for (int r0 = 0; r0 < s.n; r0 += kLinearMr) {
      if (!one_block || !rounded) round_rows(s, a.src, r0, std::min(kLinearMr, s.n - r0), xh), rounded = true;
      run_tile(s, a, p, r0, xh);
    }
}

}  // namespace m2d

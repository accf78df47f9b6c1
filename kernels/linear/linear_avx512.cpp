// Linear over packed column panels, AVX-512. Tile: R batch rows (1..8) x 32 features = 2R zmm
// accumulators; per k: 2 loads of the panel and R broadcasts from src.
// The column tail is a masked store; W's padded columns are zeros. Checked against
// linear_f32_ref (tests/kernels/test_linear.cpp).
#include <immintrin.h>

// gcc 12's _mm512_max_ps passes _mm512_undefined_ps() as the unused source of its masked builtin,
// which -Wmaybe-uninitialized then reports in every caller (as in kernels/conv2d/conv2d_avx512.cpp).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <cmath>

#include "kernels/linear/linear_pack.h"
#include "kernels/softmax/vexp_avx512.h"
#include "kernels/work_claims.h"

namespace m2d {
namespace {

inline __m512 activate(__m512 v, Activation act) {
  if (act == Activation::relu) return _mm512_max_ps(v, _mm512_setzero_ps());
  if (act == Activation::sigmoid) return vmath512::sigmoid(v);  // SE's gate (a few ulps from std::exp's)
  return v;
}

// Floats ahead in the panel stream (past the end: prefetch only). Ordinary (T0) prefetches, unlike
// the convolutions' non-temporal ones (gemm_micro_avx512.h): P's weights, 16 MB read once per
// phrase at batch 1, then stay in L3 for the next phrase.
constexpr int64_t kPrefetchW = 1024;

template <int R>
void tile(const LinearShape& s, const LinearArgs& a, int64_t p, int r0) {
  const float* w = a.weights + p * s.in * kLinearNr;
  const float* x = a.src + int64_t(r0) * s.in;
  __m512 acc[2][R][2];
  for (int u = 0; u < 2; ++u)
    for (int r = 0; r < R; ++r) acc[u][r][0] = acc[u][r][1] = _mm512_setzero_ps();
  // One accumulator chain per output whatever R is: a row's sum is then the same at every batch
  // size (nets/ promises batch-invariant results). At R = 1 the FMA latency bounds the loop at
  // 32 B of weights per 4 cycles, about what streaming them from memory gives anyway.
  constexpr int kSets = 1;
  int k = 0;
  for (; k + kSets <= s.in; k += kSets) {
    // W streams from DRAM at batch 1 (P's 16 MB once per phrase): both lines of the row 4 KiB
    // ahead (the panels are contiguous, so this runs on into the next panel). P at batch 1 in the
    // graph: 0.36-0.39 -> 0.33-0.35 ms (2 threads, alternating binaries).
    _mm_prefetch(reinterpret_cast<const char*>(w + int64_t(k) * kLinearNr + kPrefetchW), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(w + int64_t(k) * kLinearNr + kPrefetchW + 16), _MM_HINT_T0);
#pragma GCC unroll 2
    for (int u = 0; u < kSets; ++u) {
      const __m512 w0 = _mm512_loadu_ps(w + int64_t(k + u) * kLinearNr);
      const __m512 w1 = _mm512_loadu_ps(w + int64_t(k + u) * kLinearNr + 16);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) {
        const __m512 xr = _mm512_set1_ps(x[int64_t(r) * s.in + k + u]);
        acc[u][r][0] = _mm512_fmadd_ps(xr, w0, acc[u][r][0]);
        acc[u][r][1] = _mm512_fmadd_ps(xr, w1, acc[u][r][1]);
      }
    }
  }
  for (; k < s.in; ++k) {
    const __m512 w0 = _mm512_loadu_ps(w + int64_t(k) * kLinearNr);
    const __m512 w1 = _mm512_loadu_ps(w + int64_t(k) * kLinearNr + 16);
    for (int r = 0; r < R; ++r) {
      const __m512 xr = _mm512_set1_ps(x[int64_t(r) * s.in + k]);
      acc[0][r][0] = _mm512_fmadd_ps(xr, w0, acc[0][r][0]);
      acc[0][r][1] = _mm512_fmadd_ps(xr, w1, acc[0][r][1]);
    }
  }
  const int64_t o0 = p * kLinearNr;
  for (int h = 0; h < 2; ++h) {
    const int64_t o = o0 + 16 * h;
    if (o >= s.out) break;
    const int left = int(s.out - o);
    const __mmask16 m = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const __m512 bias = a.bias ? _mm512_maskz_loadu_ps(m, a.bias + o) : _mm512_setzero_ps();
    for (int r = 0; r < R; ++r) {
      __m512 v = _mm512_add_ps(_mm512_add_ps(acc[0][r][h], acc[1][r][h]), bias);
      const int64_t at = int64_t(r0 + r) * s.out + o;
      if (a.residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, a.residual + at));
      _mm512_mask_storeu_ps(a.dst + at, m, activate(v, a.act));
    }
  }
}

}  // namespace

void linear_f32_panels_avx512(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t) {
  ClaimIterator panels(t, (s.out + kLinearNr - 1) / kLinearNr, kLinearLeave);
  for (int64_t p = 0; panels.next(&p);)
    for (int r0 = 0; r0 < s.n; r0 += kLinearMr) {
      switch (s.n - r0 >= kLinearMr ? kLinearMr : s.n - r0) {
        case 1: tile<1>(s, a, p, r0); break;
        case 2: tile<2>(s, a, p, r0); break;
        case 3: tile<3>(s, a, p, r0); break;
        case 4: tile<4>(s, a, p, r0); break;
        case 5: tile<5>(s, a, p, r0); break;
        case 6: tile<6>(s, a, p, r0); break;
        case 7: tile<7>(s, a, p, r0); break;
        default: tile<8>(s, a, p, r0); break;
      }
    }
}

}  // namespace m2d

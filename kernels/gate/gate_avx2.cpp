// Res-Att gate, AVX2 (gate.h): 8 lanes, masked tail; one FMA with a shortcut.
// Checked against gate_f32_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include "kernels/gate/gate.h"

namespace m2d {

void gate_f32_avx2(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                   const ThreadSplit& t) {
  const IndexRange r = split_range(count, t);
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  for (int64_t i = r.begin; i < r.end; i += 8) {
    const int64_t left = r.end - i;
    const __m256i m = _mm256_cmpgt_epi32(_mm256_set1_epi32(int(left < 8 ? left : 8)), lanes);
    const __m256 hv = _mm256_maskload_ps(h + i, m), gv = _mm256_maskload_ps(gate + i, m);
    const __m256 v = shortcut ? _mm256_fmadd_ps(hv, gv, _mm256_maskload_ps(shortcut + i, m)) : _mm256_mul_ps(hv, gv);
    _mm256_maskstore_ps(dst + i, m, v);
  }
}

}  // namespace m2d

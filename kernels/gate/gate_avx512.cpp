// Res-Att gate, AVX-512 (gate.h): 16 lanes, masked tail; one FMA with a shortcut.
// Checked against gate_f32_ref (tests/kernels/test_small_kernels.cpp).
#include <immintrin.h>

#include "kernels/gate/gate.h"

namespace m2d {

void gate_f32_avx512(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                     const ThreadSplit& t) {
  const IndexRange r = split_range(count, t);
  for (int64_t i = r.begin; i < r.end; i += 16) {
    const int64_t left = r.end - i;
    const __mmask16 m = left >= 16 ? __mmask16(0xffff) : __mmask16((1u << left) - 1u);
    const __m512 hv = _mm512_maskz_loadu_ps(m, h + i), gv = _mm512_maskz_loadu_ps(m, gate + i);
    const __m512 v = shortcut ? _mm512_fmadd_ps(hv, gv, _mm512_maskz_loadu_ps(m, shortcut + i)) : _mm512_mul_ps(hv, gv);
    _mm512_mask_storeu_ps(dst + i, m, v);
  }
}

}  // namespace m2d

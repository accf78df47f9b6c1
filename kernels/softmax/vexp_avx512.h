// exp and sigmoid on 16 floats, AVX-512F; include only from *_avx512.cpp files.
// exp: Cephes' expf (x = n ln2 + r, |r| <= ln2/2, degree-6 polynomial, 2^n by vscalefps), about
// 1 ulp from the correctly rounded value over the clamped range [-88.4, 88.7]; results below
// that clamp are exp(-88.4) ~ 4e-39 instead of a denormal or zero.
#pragma once

#include <immintrin.h>

namespace m2d {
namespace vmath512 {

inline __m512 exp(__m512 x) {
  const __mmask16 all = 0xffff;  // maskz forms: GCC 12 warns on the plain ones' undefined passthrough
  x = _mm512_maskz_min_ps(all, _mm512_maskz_max_ps(all, x, _mm512_set1_ps(-88.37626f)), _mm512_set1_ps(88.72283f));
  const __m512 n = _mm512_maskz_roundscale_ps(all, _mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                              _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);
  __m512 p = _mm512_set1_ps(1.9875691500e-4f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
  p = _mm512_fmadd_ps(p, _mm512_mul_ps(r, r), _mm512_add_ps(r, _mm512_set1_ps(1.f)));
  return _mm512_maskz_scalef_ps(all, p, n);
}

// 1 / (1 + exp(-x)), as activate_ref's sigmoid (to a few ulps).
inline __m512 sigmoid(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.f);
  return _mm512_div_ps(one, _mm512_add_ps(one, exp(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}

}  // namespace vmath512
}  // namespace m2d

// Widening reference: one value at a time, the product in double (as nets/bn_fold.cpp).
#include <cstring>

#include "kernels/eltwise/widen.h"

namespace m2d {

namespace {

float bits_f32(uint32_t u) {
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

}  // namespace

float half_to_f32_ref(uint16_t h, HalfType type) {
  if (type == HalfType::bf16) {
    const uint32_t u = uint32_t(h) << 16;
    // A signalling NaN comes back quiet, as a widening instruction does.
    if ((u & 0x7f800000u) == 0x7f800000u && (u & 0x007fffffu)) return bits_f32(u | 0x00400000u);
    return bits_f32(u);
  }
  const uint32_t sign = uint32_t(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  uint32_t mant = h & 0x3ffu;
  if (exp == 0x1f) return bits_f32(sign | 0x7f800000u | (mant << 13) | (mant ? 0x00400000u : 0u));
  if (exp == 0) {
    if (mant == 0) return bits_f32(sign);
    // Subnormal: normalise (value = mant * 2^-24).
    int e = -1;
    do {
      ++e;
      mant <<= 1;
    } while (!(mant & 0x400u));
    return bits_f32(sign | (uint32_t(127 - 15 - e) << 23) | ((mant & 0x3ffu) << 13));
  }
  return bits_f32(sign | ((exp + 112u) << 23) | (mant << 13));
}

void widen_panels_ref(const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0, int64_t b1) {
  const int64_t panel = s.rows * s.width;
  for (int64_t b = b0; b < b1; ++b)
    for (int64_t r = 0; r < s.rows; ++r)
      for (int j = 0; j < s.width; ++j) {
        const int64_t i = b * panel + r * s.width + j;
        const float v = half_to_f32_ref(src[i], s.type);
        dst[i] = scale ? float(double(v) * scale[b * s.width + j]) : v;
      }
}

void widen_panels(Isa isa, const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0,
                  int64_t b1) {
#if M2D_HAS_AVX2
  if ((isa == Isa::avx2 || isa == Isa::avx512) && s.width % 8 == 0)
    return widen_panels_avx2(s, src, scale, dst, b0, b1);
#endif
  (void)isa;
  widen_panels_ref(s, src, scale, dst, b0, b1);
}

}  // namespace m2d

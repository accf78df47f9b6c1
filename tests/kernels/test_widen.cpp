// The 16-bit weight widening (kernels/eltwise/widen.h): the reference converts every fp16 and
// bf16 value as the weight file's reader does; every variant this CPU runs (AVX2 forced
// included, via the ISA argument) is bit-identical to the reference, with and without a scale.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "kernels/cpu_features.h"
#include "kernels/eltwise/widen.h"
#include "nets/weight_file.h"

namespace {

uint32_t bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

bool same_or_both_nan(float a, float b) { return bits(a) == bits(b) || (std::isnan(a) && std::isnan(b)); }

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("widen: the reference converts every 16-bit value like the weight file's reader") {
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f16 = m2d::half_to_f32_ref(uint16_t(h), m2d::HalfType::f16);
    const float bf16 = m2d::half_to_f32_ref(uint16_t(h), m2d::HalfType::bf16);
    CHECK(same_or_both_nan(f16, m2d::f16_to_f32(uint16_t(h))));
    CHECK(same_or_both_nan(bf16, m2d::bf16_to_f32(uint16_t(h))));
    if (!std::isnan(f16)) CHECK(m2d::f32_to_f16(f16) == h);  // exact: the narrowing undoes it
  }
}

TEST_CASE("widen: every ISA is bit-identical to the reference (f16, bf16; scale or none; 8 and 32 wide)") {
  std::mt19937 rng(5);
  for (m2d::HalfType type : {m2d::HalfType::f16, m2d::HalfType::bf16})
    for (int width : {8, 32, 12})
      for (bool scaled : {false, true}) {
        const m2d::WidenShape s{5, 37, width, type};
        std::vector<uint16_t> src(size_t(s.floats()));
        // Every bit pattern but NaN payloads' (a NaN is only checked to stay NaN).
        for (uint16_t& v : src) v = uint16_t(rng());
        std::vector<double> scale(size_t(s.blocks * width));
        for (double& v : scale) v = std::ldexp(double(rng()) / 4294967296.0 + 0.5, int(rng() % 9) - 4);
        const double* sc = scaled ? scale.data() : nullptr;
        std::vector<float> want(src.size()), got(src.size());
        m2d::widen_panels_ref(s, src.data(), sc, want.data(), 0, s.blocks);
        for (int i = 0; i <= int(m2d::best_isa()); ++i) {
          const m2d::Isa isa = m2d::Isa(i);
          CAPTURE(m2d::isa_name(isa));
          CAPTURE(width);
          CAPTURE(scaled);
          std::fill(got.begin(), got.end(), -7.f);
          // Two shares, in the order a second thread could finish first.
          m2d::widen_panels(isa, s, src.data(), sc, got.data(), 2, 5);
          m2d::widen_panels(isa, s, src.data(), sc, got.data(), 0, 2);
          size_t bad = 0;
          for (size_t k = 0; k < got.size(); ++k) bad += !same_or_both_nan(got[k], want[k]);
          CHECK(bad == 0);
        }
        // The reference's product is the fold's: float(double(w) * scale).
        if (scaled) {
          const size_t k = 3 * size_t(width) + 1;  // block 0, row 3, channel 1
          const float w = m2d::half_to_f32_ref(src[k], type);
          if (!std::isnan(w)) CHECK(same_or_both_nan(want[k], float(double(w) * scale[1])));
        }
      }
}
}

// The bf16 GEMM engine (kernels/gemm_bf16/gemm_bf16.h): the AVX-512 BF16 engine against its
// scalar twin bit for bit (same rounding of A and B, same pair order, same epilogue; sigmoid
// aside, whose vector exp differs by an ulp), and both against the fp32 reference conv2d within
// the bf16 tolerance, at the edges of the 8x32 tile, narrow panels, odd K, K past one chunk,
// strides, padding, residual, 1x1 planes (linear layers) and 1- and 2-way splits.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <ostream>
#include <vector>

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/linear_bf16/linear_bf16.h"
#include "kernels/work_claims.h"
#include "tests/kernels/kernel_test_util.h"

namespace {

using namespace m2d;
using namespace m2d_test;

// Inputs and weights are rounded to 8-bit mantissas (relative error <= 2^-9 each): over a sum of
// K random terms the error is a few 2^-9 of the output's scale: 3.4e-3 at most on these cases
// (the MESSAGE below), the bound leaves a factor of 3.
constexpr double kBf16RelTolerance = 1e-2;

struct Case {
  Conv2dShape s;
  bool residual;
  Activation act;
};

std::vector<Case> cases() {
  std::vector<Case> c;
  for (int c_out : {1, 7, 8, 9, 17})
    for (int w : {15, 16, 17, 33}) c.push_back({{1, 3, 5, w, c_out, 1, 1, 1, 0}, c_out % 2 == 1, Activation::relu});
  for (int stride : {1, 2})
    for (int hw : {4, 8, 9}) {
      c.push_back({{3, 30, hw, hw, 12, 3, 3, stride, 1}, true, Activation::relu});
      c.push_back({{2, 5, hw, hw + 3, 16, 3, 3, stride, 1}, false, Activation::none});
    }
  c.push_back({{2, 1, 32, 32, 16, 7, 7, 2, 3}, false, Activation::relu});   // the stem: K = 49, odd
  c.push_back({{2, 24, 8, 8, 40, 1, 1, 2, 0}, false, Activation::none});
  c.push_back({{1, 6, 10, 7, 9, 3, 3, 1, 0}, true, Activation::sigmoid});
  c.push_back({{2, 4700, 4, 4, 9, 1, 1, 1, 0}, true, Activation::relu});    // K past one chunk
  c.push_back({{1, 4701, 2, 2, 16, 1, 1, 1, 0}, false, Activation::relu});  // odd K past one chunk
  c.push_back({{1, 520, 4, 4, 17, 3, 3, 1, 1}, false, Activation::none});   // narrow, odd blocks
  c.push_back({{1, 64, 32, 32, 64, 1, 1, 1, 0}, true, Activation::relu});
  c.push_back({{2, 7, 32, 32, 9, 3, 3, 2, 1}, true, Activation::relu});
  // Linear layers: n images of 1x1 planes.
  for (int n : {1, 3, 8, 33}) c.push_back({{n, 96, 1, 1, 40, 1, 1, 1, 0}, n % 2 == 1, Activation::none});
  c.push_back({{8, 512, 1, 1, 1101, 1, 1, 1, 0}, false, Activation::none});
  return c;
}

std::vector<float> run(bool fast, const Case& c, int threads, const std::vector<float>& src,
                       const std::vector<uint16_t>& packed, const std::vector<float>& bias,
                       const std::vector<float>& residual) {
  const GemmConvGeom g = conv2d_gemm_geom(c.s);
  std::vector<float> dst(size_t(c.s.n) * c.s.c_out * c.s.out_h() * c.s.out_w(), -777.f);
  AlignedFloats scratch = aligned_floats(gemm_bf16_scratch_floats(g) + 16);
  const GemmBf16Args a{src.data(), packed.data(), bias.data(), c.residual ? residual.data() : nullptr, dst.data(), c.act};
  for_each_share(threads, [&](ThreadSplit t) {
#if M2D_HAS_AVX512BF16
    if (fast) return gemm_conv_bf16_avx512bf16(g, a, t, scratch.get());
#endif
    (void)fast;
    gemm_conv_bf16_scalar(g, a, t, scratch.get());
  });
  return dst;
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("bf16: rounding is to nearest even, denormals flush, NaN stays NaN") {
  const auto bits = [](float x) { return bf16_round(x); };
  CHECK(bits(1.f) == 0x3f80);
  CHECK(bits(1.f + 1.f / 256) == 0x3f80);            // a tie: to even (down)
  CHECK(bits(1.f + 3.f / 256) == 0x3f82);            // a tie: to even (up)
  CHECK(bits(1.f + 1.f / 256 + 1.f / 65536) == 0x3f81);
  CHECK(bits(-2.5f) == 0xc020);
  CHECK(bits(1e-40f) == 0x0000);                      // denormal
  CHECK(bits(-1e-40f) == 0x8000);
  CHECK(std::isnan(bf16_value(bits(NAN))));
  CHECK(bf16_value(bits(3.4e38f)) == INFINITY);      // past bf16's largest finite (3.39e38): rounds up
}

TEST_CASE("bf16 GEMM: the AVX-512 BF16 engine equals its scalar twin; both are within bf16 of fp32") {
  uint32_t seed = 90;
  double worst = 0;
  for (const Case& c : cases()) {
    const Conv2dShape& s = c.s;
    const int64_t k = int64_t(s.c_in) * s.kh * s.kw;
    const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
    const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
    const auto oihw = random_floats(size_t(s.c_out) * k, ++seed);
    const auto bias = random_floats(s.c_out, ++seed);
    const auto residual = random_floats(out, ++seed);
    std::vector<uint16_t> packed(gemm_bf16_packed_elems(s.c_out, k));
    gemm_bf16_pack_oihw(s.c_out, k, oihw.data(), packed.data());
    std::vector<float> want(out);
    conv2d_f32_nchw_ref(s, {src.data(), oihw.data(), bias.data(), c.residual ? residual.data() : nullptr, want.data(), c.act});
    CAPTURE(s.n); CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.kh); CAPTURE(s.stride);
    CAPTURE(s.pad); CAPTURE(c.residual); CAPTURE(int(c.act));
    const auto ref = run(false, c, 1, src, packed, bias, residual);
    const double err = max_rel_error(ref.data(), want.data(), out);
    worst = std::max(worst, err);
    CHECK(err <= kBf16RelTolerance);
    if (!gemm_bf16_fast_available()) continue;
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      const auto got = run(true, c, threads, src, packed, bias, residual);
      if (c.act == Activation::sigmoid) {
        CHECK(max_rel_error(got.data(), ref.data(), out) <= 1e-6);
        continue;
      }
      size_t differ = 0;
      for (size_t i = 0; i < out; ++i) differ += std::memcmp(&got[i], &ref[i], 4) != 0;
      CHECK(differ == 0);
    }
  }
  MESSAGE("bf16 GEMM vs the fp32 reference: max relative error " << worst);
  if (!gemm_bf16_fast_available()) MESSAGE("skipped the AVX-512 BF16 engine (this CPU, M2D_CPU_DISABLE or the build lacks it)");
}

TEST_CASE("bf16 linear: the AVX-512 BF16 panels equal their scalar twin; both are within bf16 of fp32") {
  uint32_t seed = 300;
  for (const LinearShape base : {LinearShape{1, 512, 512}, LinearShape{1, 33, 40}, LinearShape{1, 1024, 512},
                                 LinearShape{1, 16, 512}, LinearShape{1, 512, 1101}, LinearShape{1, 7, 17}})
    for (int n : {1, 3, 8, 11})
      for (Activation act : {Activation::none, Activation::relu, Activation::sigmoid}) {
        // Sigmoid only on the shallow sums: deep ones saturate it, and the measure (error over the
        // output's scale, <= 1) would compare a pre-activation error with a fraction of its scale.
        if (act == Activation::sigmoid && base.in > 64) continue;
        const LinearShape s{n, base.in, base.out};
        const bool with_residual = n % 2 == 1;
        const auto src = random_floats(size_t(n) * s.in, ++seed), w = random_floats(size_t(s.out) * s.in, ++seed);
        const auto bias = random_floats(size_t(s.out), ++seed), residual = random_floats(size_t(n) * s.out, ++seed);
        std::vector<uint16_t> packed(linear_bf16_packed_elems(s.in, s.out));
        linear_bf16_pack_out_in(s.in, s.out, w.data(), packed.data());
        std::vector<float> want(size_t(n) * s.out), ref(want.size(), -777.f), got(want.size(), -777.f);
        linear_f32_ref(s, {src.data(), w.data(), bias.data(), with_residual ? residual.data() : nullptr, want.data(), act});
        AlignedFloats scratch = aligned_floats(linear_bf16_scratch_floats(s.in));
        const LinearBf16Args a{src.data(), packed.data(), bias.data(), with_residual ? residual.data() : nullptr,
                               ref.data(), act};
        CAPTURE(n); CAPTURE(s.in); CAPTURE(s.out); CAPTURE(int(act));
        for_each_share(2, [&](ThreadSplit t) { linear_bf16_panels_scalar(s, a, t, scratch.get()); });
        CHECK(max_rel_error(ref.data(), want.data(), want.size()) <= kBf16RelTolerance);
        if (!gemm_bf16_fast_available()) continue;
#if M2D_HAS_AVX512BF16
        for (int threads : {1, 2}) {
          CAPTURE(threads);
          LinearBf16Args b = a;
          b.dst = got.data();
          for_each_share(threads, [&](ThreadSplit t) { linear_bf16_panels_avx512bf16(s, b, t, scratch.get()); });
          if (act == Activation::sigmoid) {
            CHECK(max_rel_error(got.data(), ref.data(), got.size()) <= 1e-6);
            continue;
          }
          size_t differ = 0;
          for (size_t i = 0; i < got.size(); ++i) differ += std::memcmp(&got[i], &ref[i], 4) != 0;
          CHECK(differ == 0);
        }
#endif
      }
}

TEST_CASE("bf16 Winograd: the AVX-512 BF16 engine matches its scalar twin; both are within bf16 of fp32") {
  // The transforms are fp32 in both, in different orders, so V can round to a neighbouring bf16
  // here and there: the twins agree to 2e-3 of the output's scale, not bit for bit. Both tiles
  // against the twin; against fp32 the tile bf16 layers take (winograd_bf16_tile_for: F(2x2)).
  uint32_t seed = 700;
  double worst = 0;
  for (const Conv2dShape s : {Conv2dShape{1, 3, 8, 8, 8, 3, 3, 1, 1}, Conv2dShape{3, 17, 8, 8, 9, 3, 3, 1, 1},
                              Conv2dShape{2, 8, 16, 16, 24, 3, 3, 1, 1}, Conv2dShape{1, 64, 32, 32, 64, 3, 3, 1, 1},
                              Conv2dShape{2, 33, 8, 14, 17, 3, 3, 1, 1}, Conv2dShape{2, 128, 16, 16, 128, 3, 3, 1, 1},
                              Conv2dShape{1, 256, 8, 8, 32, 3, 3, 1, 1}, Conv2dShape{2, 5, 16, 48, 9, 3, 3, 1, 1}}) {
   for (const WinogradTile tile : {WinogradTile::f2x2, WinogradTile::f4x4}) {
    if (tile == WinogradTile::f4x4 ? !winograd43_applies(s, nullptr) : !winograd_applies(s, nullptr)) continue;
    const size_t out = size_t(s.n) * s.c_out * s.h * s.w;
    const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
    const auto oihw = random_floats(size_t(s.c_out) * s.c_in * 9, ++seed);
    const auto bias = random_floats(size_t(s.c_out), ++seed), residual = random_floats(out, ++seed);
    std::vector<uint16_t> packed(winograd_bf16_packed_elems(tile, s.c_out, s.c_in));
    winograd_bf16_pack_oihw(tile, s.c_out, s.c_in, oihw.data(), packed.data());
    std::vector<float> want(out), ref(out, -777.f), got(out, -777.f);
    conv2d_f32_nchw_ref(s, {src.data(), oihw.data(), bias.data(), residual.data(), want.data(), Activation::relu});
    AlignedFloats scratch = aligned_floats(winograd_bf16_scratch_floats(tile, s) + 16);
    GemmBf16Args a{src.data(), packed.data(), bias.data(), residual.data(), ref.data(), Activation::relu};
    CAPTURE(s.n); CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(int(tile));
    for_each_share(1, [&](ThreadSplit t) { conv2d_bf16_winograd_scalar(tile, s, a, t, scratch.get()); });
    const double err = max_rel_error(ref.data(), want.data(), out);
    if (tile == winograd_bf16_tile_for(s)) {
      worst = std::max(worst, err);
      CHECK(err <= kBf16RelTolerance);
    }
    if (!gemm_bf16_fast_available()) continue;
#if M2D_HAS_AVX512BF16
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      a.dst = got.data();
      for_each_share(threads, [&](ThreadSplit t) { conv2d_bf16_winograd_avx512bf16(tile, s, a, t, scratch.get()); });
      CHECK(max_rel_error(got.data(), ref.data(), out) <= 2e-3);
    }
#endif
   }
  }
  MESSAGE("bf16 Winograd vs the fp32 reference: max relative error " << worst);
}
}

// The int8 kernels (kernels/gemm_int8/gemm_int8.h): the AVX-512 VNNI GEMM engine and linear
// panels against their scalar twins bit for bit (same quantisation, exact integer sums, the same
// fp32 epilogue; sigmoid aside, whose vector exp differs by an ulp), and the twins against the
// fp32 references within the int8 tolerance, at the edges of the 8x32 tile, narrow panels, K not
// a multiple of 4, K past one chunk, strides, padding (which must quantise to the zero point),
// residual, both zero points (inputs >= 0 and signed inputs), 1- and 2-way splits.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/work_claims.h"
#include "tests/kernels/kernel_test_util.h"

namespace {

using namespace m2d;
using namespace m2d_test;

// Weights and inputs each carry a rounding error of up to half a step (1/254 of the largest
// magnitude, 1/510 for u8 inputs >= 0); over K random terms the output's error is ~1e-2 of its
// scale at most on these cases (the MESSAGE below prints the worst), the bound leaves room.
constexpr double kInt8RelTolerance = 3e-2;

struct Case {
  Conv2dShape s;
  bool residual;
  Activation act;
  bool signed_src;  // inputs in [-1, 1] (zero point 128) or [0, 1] (zero point 0)
};

std::vector<Case> cases() {
  std::vector<Case> c;
  for (int c_out : {1, 7, 8, 9, 17})
    for (int w : {15, 16, 17, 33}) c.push_back({{1, 3, 5, w, c_out, 1, 1, 1, 0}, c_out % 2 == 1, Activation::relu, w % 2 == 1});
  for (int stride : {1, 2})
    for (int hw : {4, 8, 9}) {
      c.push_back({{3, 30, hw, hw, 12, 3, 3, stride, 1}, true, Activation::relu, false});
      c.push_back({{2, 5, hw, hw + 3, 16, 3, 3, stride, 1}, false, Activation::none, true});
    }
  c.push_back({{2, 1, 32, 32, 16, 7, 7, 2, 3}, false, Activation::relu, true});   // the stem: K = 49
  c.push_back({{2, 24, 8, 8, 40, 1, 1, 2, 0}, false, Activation::none, false});
  c.push_back({{1, 6, 10, 7, 9, 3, 3, 1, 0}, true, Activation::sigmoid, true});
  c.push_back({{2, 4700, 4, 4, 9, 1, 1, 1, 0}, true, Activation::relu, false});    // K past one chunk
  c.push_back({{1, 4701, 2, 2, 16, 1, 1, 1, 0}, false, Activation::relu, true});   // K % 4 = 1 past one chunk
  c.push_back({{1, 520, 4, 4, 17, 3, 3, 1, 1}, false, Activation::none, false});   // narrow, odd blocks
  c.push_back({{1, 64, 32, 32, 64, 1, 1, 1, 0}, true, Activation::relu, false});
  c.push_back({{2, 7, 32, 32, 9, 3, 3, 2, 1}, true, Activation::relu, true});
  for (int n : {1, 3, 8, 33}) c.push_back({{n, 96, 1, 1, 40, 1, 1, 1, 0}, n % 2 == 1, Activation::none, true});
  return c;
}

// What a quantised layer carries: s8 weights, their dequantised fp32 copy (for the reference),
// the packed panel, w_sum and dequant; the input's scale and zero point.
struct Quantised {
  std::vector<float> w_fp32;  // w8 * w_scale: what the int8 layer multiplies by
  std::vector<int8_t> packed;
  std::vector<int32_t> w_sum;
  std::vector<float> dequant;
  float src_scale = 1;
  int zero_point = 0;
};

Quantised quantise(int rows, int64_t k, const std::vector<float>& w, bool signed_src, bool linear) {
  Quantised q;
  std::vector<int8_t> w8(w.size());
  std::vector<float> scale(static_cast<size_t>(rows));
  int8_quantize_rows(rows, k, w.data(), w8.data(), scale.data());
  q.w_fp32.resize(w.size());
  for (size_t i = 0; i < w.size(); ++i) q.w_fp32[i] = float(w8[i]) * scale[i / size_t(k)];
  q.zero_point = signed_src ? kInt8SignedZeroPoint : 0;
  q.src_scale = signed_src ? 1.f / 127.f : 1.f / 255.f;  // the inputs' range, [-1, 1] or [0, 1]
  q.w_sum.resize(size_t(rows));
  q.packed.resize(linear ? linear_int8_packed_bytes(int(k), rows) : gemm_int8_packed_bytes(rows, k));
  if (linear) linear_int8_pack(int(k), rows, w8.data(), q.packed.data(), q.w_sum.data());
  else gemm_int8_pack(rows, k, w8.data(), q.packed.data(), q.w_sum.data());
  for (int r = 0; r < rows; ++r) q.dequant.push_back(q.src_scale * scale[size_t(r)]);
  return q;
}

size_t count_differ(const std::vector<float>& a, const std::vector<float>& b) {
  size_t differ = 0;
  for (size_t i = 0; i < a.size(); ++i) differ += std::memcmp(&a[i], &b[i], 4) != 0;
  return differ;
}

// The VNNI kernel (run(t) into got, for every share of 1 and 2 threads) against the twin's `ref`:
// bit for bit, or within 1e-6 with sigmoid (its vector exp).
template <class Run>
void check_fast_equals_twin(std::vector<float>& got, const std::vector<float>& ref, Activation act, Run&& run) {
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    std::fill(got.begin(), got.end(), -777.f);
    for_each_share(threads, run);
    if (act == Activation::sigmoid) CHECK(max_rel_error(got.data(), ref.data(), got.size()) <= 1e-6);
    else CHECK(count_differ(got, ref) == 0);
  }
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("int8: activation quantisation rounds to nearest even and clamps to u8") {
  CHECK(int8_quantize_u8(0.f, 10.f, 0) == 0);
  CHECK(int8_quantize_u8(0.25f, 10.f, 0) == 2);     // 2.5: a tie, to even
  CHECK(int8_quantize_u8(0.35f, 10.f, 0) == 4);     // 3.5 (3.4999998 in fp32 x 10 = 3.5): to even
  CHECK(int8_quantize_u8(-1.f, 10.f, 0) == 0);      // below the range: 0
  CHECK(int8_quantize_u8(1e30f, 10.f, 0) == 255);   // above: 255, no int overflow
  CHECK(int8_quantize_u8(0.f, 10.f, 128) == 128);   // zero is the zero point (the im2col padding)
  CHECK(int8_quantize_u8(-1e30f, 10.f, 128) == 0);
  CHECK(int8_quantize_u8(-12.7f, 10.f, 128) == 1);  // -127
  CHECK(int8_quantize_u8(NAN, 10.f, 128) == 0);
  std::vector<int8_t> w8(4);
  float scale = 0;
  const float w[4] = {0.5f, -1.27f, 0.005f, 0.f};
  int8_quantize_rows(1, 4, w, w8.data(), &scale);
  CHECK(scale == doctest::Approx(0.01f));
  CHECK(w8 == std::vector<int8_t>{50, -127, 0, 0});  // 0.5 (a tie) to even
  const float zeros[3] = {0.f, 0.f, 0.f};
  int8_quantize_rows(1, 3, zeros, w8.data(), &scale);
  CHECK(scale == 1.f);
}

TEST_CASE("int8 GEMM: the AVX-512 VNNI engine equals its scalar twin; both are within int8 of fp32") {
  uint32_t seed = 1900;
  double worst = 0;
  for (const Case& c : cases()) {
    const Conv2dShape& s = c.s;
    const int64_t k = int64_t(s.c_in) * s.kh * s.kw;
    const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
    const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed, c.signed_src ? -1.f : 0.f, 1.f);
    const auto oihw = random_floats(size_t(s.c_out) * k, ++seed);
    const auto bias = random_floats(s.c_out, ++seed), residual = random_floats(out, ++seed);
    const Quantised q = quantise(s.c_out, k, oihw, c.signed_src, false);
    std::vector<float> want(out);
    conv2d_f32_nchw_ref(s, {src.data(), q.w_fp32.data(), bias.data(), c.residual ? residual.data() : nullptr, want.data(), c.act});
    CAPTURE(s.n); CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.kh); CAPTURE(s.stride);
    CAPTURE(s.pad); CAPTURE(c.residual); CAPTURE(int(c.act)); CAPTURE(c.signed_src);
    const GemmConvGeom g = conv2d_gemm_geom(s);
    AlignedFloats scratch = aligned_floats(gemm_int8_scratch_floats(g) + 16);
    std::vector<float> ref(out, -777.f), got(out, -777.f);
    GemmInt8Args a{src.data(), 1.f / q.src_scale, q.zero_point, q.packed.data(), q.w_sum.data(), q.dequant.data(),
                   bias.data(), c.residual ? residual.data() : nullptr, ref.data(), c.act};
    for_each_share(1, [&](ThreadSplit t) { gemm_conv_int8_scalar(g, a, t, scratch.get()); });
    const double err = max_rel_error(ref.data(), want.data(), out);
    worst = std::max(worst, err);
    CHECK(err <= kInt8RelTolerance);
    if (!gemm_int8_fast_available()) continue;
#if M2D_HAS_AVX512VNNI
    a.dst = got.data();
    check_fast_equals_twin(got, ref, c.act, [&](ThreadSplit t) { gemm_conv_int8_avx512vnni(g, a, t, scratch.get()); });
#endif
  }
  MESSAGE("int8 GEMM vs the fp32 reference (fp32 inputs, dequantised weights): max relative error " << worst);
  if (!gemm_int8_fast_available()) MESSAGE("skipped the AVX-512 VNNI engine (this CPU, M2D_CPU_DISABLE or the build lacks it)");
}

TEST_CASE("int8 linear: the AVX-512 VNNI panels equal their scalar twin; both are within int8 of fp32") {
  uint32_t seed = 2300;
  double worst = 0;
  for (const LinearShape base : {LinearShape{1, 512, 512}, LinearShape{1, 33, 40}, LinearShape{1, 1024, 512},
                                 LinearShape{1, 16, 512}, LinearShape{1, 512, 1101}, LinearShape{1, 7, 17}})
    for (int n : {1, 3, 8, 11})
      for (Activation act : {Activation::none, Activation::relu, Activation::sigmoid}) {
        if (act == Activation::sigmoid && base.in > 64) continue;  // deep sums saturate it (test_gemm_bf16)
        const LinearShape s{n, base.in, base.out};
        const bool with_residual = n % 2 == 1, signed_src = n != 8;
        const auto src = random_floats(size_t(n) * s.in, ++seed, signed_src ? -1.f : 0.f, 1.f);
        const auto w = random_floats(size_t(s.out) * s.in, ++seed);
        const auto bias = random_floats(size_t(s.out), ++seed), residual = random_floats(size_t(n) * s.out, ++seed);
        const Quantised q = quantise(s.out, s.in, w, signed_src, true);
        std::vector<float> want(size_t(n) * s.out), ref(want.size(), -777.f), got(want.size(), -777.f);
        linear_f32_ref(s, {src.data(), q.w_fp32.data(), bias.data(), with_residual ? residual.data() : nullptr, want.data(), act});
        AlignedFloats scratch = aligned_floats(linear_int8_scratch_floats(s.in));
        LinearInt8Args a{src.data(), 1.f / q.src_scale, q.zero_point, q.packed.data(), q.w_sum.data(), q.dequant.data(),
                         bias.data(), with_residual ? residual.data() : nullptr, ref.data(), act};
        CAPTURE(n); CAPTURE(s.in); CAPTURE(s.out); CAPTURE(int(act)); CAPTURE(signed_src);
        for_each_share(2, [&](ThreadSplit t) { linear_int8_panels_scalar(s, a, t, scratch.get()); });
        const double err = max_rel_error(ref.data(), want.data(), want.size());
        worst = std::max(worst, err);
        CHECK(err <= kInt8RelTolerance);
        if (!gemm_int8_fast_available()) continue;
#if M2D_HAS_AVX512VNNI
        a.dst = got.data();
        check_fast_equals_twin(got, ref, act, [&](ThreadSplit t) { linear_int8_panels_avx512vnni(s, a, t, scratch.get()); });
#endif
      }
  MESSAGE("int8 linear vs the fp32 reference: max relative error " << worst);
}
}

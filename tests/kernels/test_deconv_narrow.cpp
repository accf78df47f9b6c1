// The direct narrow transposed convolution (c_out < 8) on every engine the CPU runs (AVX2 forced
// included) against conv_transpose2d_f32_nchw_ref: D1's last layer (k4 s2 p1 -> 1 channel),
// every c_out 1..7, widths off the vector lengths, k < stride, odd strides, all activations,
// 1/2/3-way splits; and bit-for-bit the same outputs whatever the split or the batch.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/cpu_features.h"
#include "tests/kernels/kernel_test_util.h"

namespace {

using namespace m2d;
using namespace m2d_test;

std::vector<float> run_narrow(Isa isa, const DeconvGeom& d, int threads, const std::vector<float>& src,
                              const std::vector<float>& w, const std::vector<float>& bias, Activation act) {
  AlignedFloats packed = aligned_floats(deconv_narrow_packed_floats(d));
  deconv_narrow_pack(d, w.data(), packed.get());
  AlignedFloats scratch = aligned_floats(deconv_narrow_scratch_floats(d));
  std::vector<float> dst(size_t(d.n) * d.c_out * d.out_h() * d.out_w(), -777.f);
  for_each_share(threads, [&](const ThreadSplit& t) {
    deconv_narrow_f32(isa, d, src.data(), packed.get(), bias.data(), dst.data(), act, t, scratch.get());
  });
  return dst;
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("deconv_narrow: every engine matches the ConvTranspose2d reference") {
  const std::vector<ConvTranspose2dShape> shapes = {
      {2, 64, 16, 16, 1, 4, 2, 1}, {1, 9, 37, 21, 1, 4, 2, 1},  {2, 5, 7, 40, 2, 4, 2, 1}, {1, 3, 6, 70, 3, 3, 1, 1},
      {1, 4, 5, 9, 4, 5, 3, 2},    {2, 6, 3, 17, 5, 2, 2, 0},   {1, 7, 4, 33, 6, 3, 2, 0}, {1, 2, 9, 8, 7, 4, 2, 1},
      {1, 1, 1, 1, 1, 4, 1, 0},    {1, 3, 4, 130, 1, 1, 1, 0},  {1, 2, 3, 5, 2, 3, 4, 1}};
  uint32_t seed = 700;
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) {
      MESSAGE("skipped " << isa_name(isa));
      continue;
    }
    for (const ConvTranspose2dShape& s : shapes)
      for (Activation act : {Activation::none, Activation::relu, Activation::sigmoid}) {
        const DeconvGeom d = deconv_geom(s);
        REQUIRE(deconv_narrow_applies(d));
        const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
        const auto w = random_floats(size_t(s.c_in) * s.c_out * s.k * s.k, ++seed);
        const auto bias = random_floats(s.c_out, ++seed);
        std::vector<float> want(size_t(s.n) * s.c_out * s.out_h() * s.out_w());
        conv_transpose2d_f32_nchw_ref(s, {src.data(), w.data(), bias.data(), want.data(), act});
        CAPTURE(std::string(isa_name(isa)));
        CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.k); CAPTURE(s.stride); CAPTURE(s.pad);
        CAPTURE(int(act));
        const auto one = run_narrow(isa, d, 1, src, w, bias, act);
        CHECK(max_rel_error(one.data(), want.data(), want.size()) <= kKernelRelTolerance);
        for (int threads : {2, 3}) {
          CAPTURE(threads);
          const auto got = run_narrow(isa, d, threads, src, w, bias, act);
          CHECK(got == one);  // the split does not change a bit
        }
        if (s.n > 1) {  // nor does the batch: image 0 alone
          DeconvGeom d1 = d;
          d1.n = 1;
          const auto alone = run_narrow(isa, d1, 2, src, w, bias, act);
          CHECK(std::vector<float>(one.begin(), one.begin() + alone.size()) == alone);
        }
      }
  }
}

TEST_CASE("deconv_narrow: applies to c_out < 8 only") {
  CHECK(deconv_narrow_applies(deconv_geom(ConvTranspose2dShape{8, 64, 64, 64, 1, 4, 2, 1})));
  CHECK(deconv_narrow_applies(deconv_geom(ConvTranspose2dShape{8, 64, 64, 64, 7, 4, 2, 1})));
  CHECK_FALSE(deconv_narrow_applies(deconv_geom(ConvTranspose2dShape{8, 128, 64, 64, 8, 3, 1, 1})));
}
}

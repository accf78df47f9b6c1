// The phase decomposition of transposed convolutions on every engine the CPU runs, against the
// ConvTranspose2d/1d references: D1's k4 s2 p1 and k3 s1 p1 layers, kernels smaller than and
// not a multiple of the stride, channel and column tails, batch folding, 1- and 2-way splits,
// several bands of phase rows;
// the k3 s1 p1 layers also through the Winograd engine, as the fast backend runs them, and the
// k4 s2 p1 layers through the F(3x3, 2x2) Winograd engine (winograd_deconv.h).
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"
#include "kernels/cpu_features.h"
#include "kernels/winograd/winograd.h"
#include "kernels/winograd/winograd_deconv.h"
#include "kernels/work_claims.h"
#include "tests/kernels/kernel_test_util.h"

namespace {

using namespace m2d;
using namespace m2d_test;

std::vector<float> run_phases(Isa isa, const DeconvGeom& d, int threads, const std::vector<float>& src,
                              const std::vector<float>& w, const std::vector<float>& bias, Activation act) {
  AlignedFloats packed = aligned_floats(deconv_packed_floats(d));
  deconv_pack(d, w.data(), packed.get());
  AlignedFloats scratch = aligned_floats(deconv_scratch_floats(d));
  std::vector<float> dst(size_t(d.n) * d.c_out * d.out_h() * d.out_w(), -777.f);
  for_each_share(threads, [&](const ThreadSplit& t) {
    deconv_f32_phases(isa, d, src.data(), packed.get(), bias.data(), dst.data(), act, t, scratch.get());
  });
  return dst;
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("conv_transpose2d: phases on every engine match the reference") {
  const std::vector<ConvTranspose2dShape> shapes = {
      {2, 16, 4, 4, 12, 4, 2, 1},  {1, 8, 8, 8, 8, 4, 2, 1},  {3, 9, 5, 7, 17, 3, 1, 1}, {1, 4, 1, 1, 9, 4, 1, 0},
      {2, 5, 6, 3, 3, 3, 2, 0},    {1, 6, 4, 5, 1, 4, 2, 1},  {1, 3, 3, 3, 4, 5, 3, 2}, {1, 40, 16, 16, 8, 4, 2, 1},
      // Output large enough for several bands of phase rows (kDeconvBandBytes), the last one short.
      {1, 8, 32, 32, 256, 4, 2, 1}, {2, 6, 17, 24, 264, 4, 2, 1}};
  uint32_t seed = 100;
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) {
      MESSAGE("skipped " << isa_name(isa));
      continue;
    }
    for (const ConvTranspose2dShape& s : shapes) {
      const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
      const auto w = random_floats(size_t(s.c_in) * s.c_out * s.k * s.k, ++seed);
      const auto bias = random_floats(s.c_out, ++seed);
      std::vector<float> want(size_t(s.n) * s.c_out * s.out_h() * s.out_w());
      conv_transpose2d_f32_nchw_ref(s, {src.data(), w.data(), bias.data(), want.data(), Activation::relu});
      for (int threads : {1, 2}) {
        CAPTURE(isa_name(isa));
        CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.k); CAPTURE(s.stride); CAPTURE(s.pad);
        CAPTURE(threads);
        const auto got = run_phases(isa, deconv_geom(s), threads, src, w, bias, Activation::relu);
        CHECK(max_rel_error(got.data(), want.data(), want.size()) <= kKernelRelTolerance);
      }
    }
  }
}

TEST_CASE("conv_transpose2d: k3 s1 p1 as a Winograd 3x3 convolution matches the reference") {
  // D1.4 / D1.6's route (nets/fast_deconv.cpp): flipped, channel-swapped weights on the Winograd
  // engine, every engine this CPU runs (scalar twin included), 1- and 2-way splits.
  const std::vector<ConvTranspose2dShape> shapes = {{2, 16, 8, 8, 12, 3, 1, 1}, {1, 9, 32, 32, 17, 3, 1, 1},
                                                    {3, 5, 16, 10, 8, 3, 1, 1}};
  uint32_t seed = 300;
  for (Isa isa : {Isa::avx512, Isa::scalar}) {
    if (!cpu_supports(isa)) continue;
    for (const ConvTranspose2dShape& s : shapes) {
      const Conv2dShape cs{s.n, s.c_in, s.h, s.w, s.c_out, 3, 3, 1, 1};
      REQUIRE(winograd_applies(cs, nullptr));
      const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
      const auto w = random_floats(size_t(s.c_in) * s.c_out * 9, ++seed);
      const auto bias = random_floats(size_t(s.c_out), ++seed);
      const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
      std::vector<float> want(out);
      conv_transpose2d_f32_nchw_ref(s, {src.data(), w.data(), bias.data(), want.data(), Activation::relu});
      AlignedFloats packed = aligned_floats(winograd_packed_floats(s.c_out, s.c_in));
      winograd_pack_transposed(s.c_in, s.c_out, w.data(), packed.get());
      AlignedFloats scratch = aligned_floats(winograd_scratch_floats(cs));
      for (int threads : {1, 2}) {
        CAPTURE(std::string(isa_name(isa)));
        CAPTURE(threads);
        CAPTURE(s.c_in);
        CAPTURE(s.h);
        std::vector<float> got(out, -777.f);
        for_each_share(threads, [&](const ThreadSplit& t) {
          conv2d_f32_winograd(isa, cs, {src.data(), packed.get(), bias.data(), nullptr, got.data(), Activation::relu}, t,
                              scratch.get());
        });
        CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
      }
    }
  }
}

TEST_CASE("conv_transpose1d: phases on every engine match the reference") {
  const std::vector<ConvTranspose1dShape> shapes = {{2, 32, 4, 16, 2, 2, 0}, {3, 7, 9, 5, 2, 2, 0}, {1, 4, 6, 3, 3, 2, 1}};
  uint32_t seed = 200;
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) continue;
    for (const ConvTranspose1dShape& s : shapes) {
      const auto src = random_floats(size_t(s.n) * s.c_in * s.w, ++seed);
      const auto w = random_floats(size_t(s.c_in) * s.c_out * s.k, ++seed);
      const auto bias = random_floats(s.c_out, ++seed);
      std::vector<float> want(size_t(s.n) * s.c_out * s.out_w());
      conv_transpose1d_f32_ncw_ref(s, {src.data(), w.data(), bias.data(), want.data(), Activation::relu});
      CAPTURE(isa_name(isa)); CAPTURE(s.c_in); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.k); CAPTURE(s.stride);
      const auto got = run_phases(isa, deconv_geom(s), 2, src, w, bias, Activation::relu);
      CHECK(max_rel_error(got.data(), want.data(), want.size()) <= kKernelRelTolerance);
    }
  }
}

TEST_CASE("conv_transpose2d: k4 s2 p1 on the F(3x3, 2x2) Winograd engine matches the reference") {
  // D1.3 / D1.5's route: ragged grids (2h + 1 not a multiple of 6, the cropped row and column
  // -1), tiles of one panel from several images and tile rows, a narrow last panel, several
  // panels per image, channel counts that are not multiples of 8, 1- and 2-way splits, items
  // claimed by another thread; the AVX-512 engine and its scalar twin.
  const std::vector<ConvTranspose2dShape> shapes = {{2, 16, 8, 8, 12, 4, 2, 1},   {1, 9, 8, 10, 6, 4, 2, 1},
                                                    {3, 5, 16, 10, 8, 4, 2, 1},   {2, 7, 9, 13, 10, 4, 2, 1},
                                                    {1, 24, 32, 32, 8, 4, 2, 1},  {1, 40, 16, 16, 16, 4, 2, 1},
                                                    {4, 3, 11, 8, 2, 4, 2, 1}};
  uint32_t seed = 400;
  for (Isa isa : {Isa::avx512, Isa::scalar}) {
    if (!cpu_supports(isa)) continue;
    for (const ConvTranspose2dShape& s : shapes) {
      REQUIRE(winograd_deconv_applies(s, nullptr));
      const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
      const auto w = random_floats(size_t(s.c_in) * s.c_out * 16, ++seed);
      const auto bias = random_floats(size_t(s.c_out), ++seed);
      const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
      std::vector<float> want(out);
      conv_transpose2d_f32_nchw_ref(s, {src.data(), w.data(), bias.data(), want.data(), Activation::relu});
      AlignedFloats packed = aligned_floats(winograd_deconv_packed_floats(s.c_in, s.c_out));
      winograd_deconv_pack(s.c_in, s.c_out, w.data(), packed.get());
      AlignedFloats scratch = aligned_floats(winograd_deconv_scratch_floats(s));
      for (int threads : {1, 2}) {
        CAPTURE(std::string(isa_name(isa)));
        CAPTURE(threads); CAPTURE(s.n); CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out);
        std::vector<float> got(out, -777.f);  // every output written: a missed one stays -777
        for_each_share(threads, [&](const ThreadSplit& t) {
          conv_transpose2d_f32_winograd(isa, s, {src.data(), packed.get(), bias.data(), got.data(), Activation::relu}, t,
                                        scratch.get());
        });
        CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
        // Items another thread took over (work claims): the same bits.
        WorkClaims claims;
        std::vector<float> taken(out, -777.f);
        for_each_share(threads, [&](ThreadSplit t) {
          t.claims = &claims;
          conv_transpose2d_f32_winograd(isa, s, {src.data(), packed.get(), bias.data(), taken.data(), Activation::relu},
                                        t, scratch.get());
        });
        CHECK(taken == got);
      }
    }
  }
}

TEST_CASE("conv_transpose2d: the F(3x3, 2x2) Winograd engine takes only the shapes it is built for") {
  std::string why;
  CHECK(winograd_deconv_applies({8, 256, 16, 16, 256, 4, 2, 1}, &why));  // D1.3
  CHECK(winograd_deconv_applies({8, 128, 32, 32, 128, 4, 2, 1}, &why));  // D1.5
  CHECK_FALSE(winograd_deconv_applies({8, 512, 4, 4, 512, 4, 2, 1}, &why));  // D1.1: 4x4 input
  CHECK(why.find("8x8") != std::string::npos);
  CHECK_FALSE(winograd_deconv_applies({8, 512, 8, 8, 256, 4, 2, 1}, &why));  // D1.2: V would leave L2
  CHECK(why.find("256 input channels") != std::string::npos);
  CHECK_FALSE(winograd_deconv_applies({1, 8, 8, 8, 7, 4, 2, 1}, &why));
  CHECK_FALSE(winograd_deconv_applies({1, 8, 8, 8, 8, 3, 1, 1}, &why));
  CHECK_FALSE(winograd_deconv_applies({1, 8, 8, 8, 8, 4, 2, 0}, &why));
}

}

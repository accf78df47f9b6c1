// The small kernels' SIMD twins against their references on every engine the CPU runs (AVX2
// forced included): max-pool 3x3/2 pad 1 (odd / even / tiny sizes, all-negative inputs so the
// -inf padding matters), the innermost-axis mean (bit for bit), softmax (rel. error <= 1e-5;
// wide value ranges, tails), the Res-Att gate (FMA: rel. error <= 1e-5; aliased dst),
// and each with 1/2/3-way splits giving the same bits.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "kernels/eltwise/eltwise.h"
#include "kernels/gate/gate.h"
#include "kernels/maxpool2d/maxpool2d_fast.h"
#include "kernels/mean/mean_fast.h"
#include "kernels/softmax/softmax.h"
#include "tests/kernels/kernel_test_util.h"

using namespace m2d;
using namespace m2d_test;

namespace {

const Isa kIsas[] = {Isa::avx512, Isa::avx2, Isa::scalar};

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("maxpool2d 3x3/2 pad 1: every engine equals the reference") {
  uint32_t seed = 900;
  const std::vector<Maxpool2dShape> shapes = {{2, 3, 64, 64, 3, 2, 1}, {1, 2, 33, 47, 3, 2, 1}, {1, 1, 1, 1, 3, 2, 1},
                                              {1, 2, 2, 3, 3, 2, 1},   {3, 1, 17, 16, 3, 2, 1}, {1, 1, 5, 95, 3, 2, 1}};
  for (Isa isa : kIsas) {
    if (!cpu_supports(isa)) {
      MESSAGE("skipped " << isa_name(isa));
      continue;
    }
    for (const Maxpool2dShape& s : shapes) {
      REQUIRE(maxpool2d_fast_applies(s));
      const auto src = random_floats(size_t(s.n) * s.c * s.h * s.w, ++seed, -2.f, -0.5f);
      std::vector<float> want(size_t(s.n) * s.c * s.out_h() * s.out_w());
      maxpool2d_f32_nchw_ref(s, {src.data(), want.data()});
      for (int threads : {1, 2, 3}) {
        std::vector<float> got(want.size(), 777.f);
        for_each_share(threads, [&](const ThreadSplit& t) { maxpool2d_f32(isa, s, {src.data(), got.data()}, t); });
        CAPTURE(std::string(isa_name(isa))); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(threads);
        CHECK(got == want);
      }
    }
  }
  // Other windows fall back to the reference.
  const Maxpool2dShape other{1, 2, 9, 9, 2, 2, 0};
  CHECK_FALSE(maxpool2d_fast_applies(other));
  const auto src = random_floats(2 * 81, 5);
  std::vector<float> want(2 * 16), got(2 * 16);
  maxpool2d_f32_nchw_ref(other, {src.data(), want.data()});
  maxpool2d_f32(best_isa(), other, {src.data(), got.data()}, ThreadSplit{});
  CHECK(got == want);
}

TEST_CASE("mean over the last axis: every engine equals the reference bit for bit") {
  uint32_t seed = 950;
  for (Isa isa : kIsas) {
    if (!cpu_supports(isa)) continue;
    for (int64_t rows : {1, 7, 16, 17, 2048 + 5})
      for (int64_t len : {1, 3, 4, 16, 37}) {
        const auto src = random_floats(size_t(rows * len), ++seed, -3.f, 5.f);
        std::vector<float> want(static_cast<size_t>(rows));
        mean_f32_lastaxis_ref({rows, len}, {src.data(), want.data()});
        for (int threads : {1, 2, 3}) {
          std::vector<float> got(want.size(), 777.f);
          for_each_share(threads, [&](const ThreadSplit& t) { mean_f32_lastaxis(isa, {rows, len}, {src.data(), got.data()}, t); });
          CAPTURE(std::string(isa_name(isa))); CAPTURE(rows); CAPTURE(len); CAPTURE(threads);
          CHECK(got == want);
        }
      }
  }
}

TEST_CASE("softmax: every engine matches the reference") {
  uint32_t seed = 970;
  for (Isa isa : kIsas) {
    if (!cpu_supports(isa)) continue;
    for (int64_t cols : {1, 5, 16, 17, 1101})
      for (float spread : {1.f, 30.f, 200.f}) {
        const int64_t rows = 5;
        const auto src = random_floats(size_t(rows * cols), ++seed, -spread, spread);
        std::vector<float> want(src.size());
        softmax_f32_ref(rows, cols, src.data(), want.data());
        std::vector<float> one(src.size(), 777.f);
        softmax_f32(isa, rows, cols, src.data(), one.data());
        CAPTURE(std::string(isa_name(isa))); CAPTURE(cols); CAPTURE(spread);
        for (int64_t r = 0; r < rows; ++r)  // per row: each row is its own distribution
          CHECK(max_rel_error(one.data() + r * cols, want.data() + r * cols, size_t(cols)) <= kKernelRelTolerance);
        for (int threads : {2, 3}) {
          std::vector<float> got(src.size(), 777.f);
          for_each_share(threads, [&](const ThreadSplit& t) { softmax_f32(isa, rows, cols, src.data(), got.data(), t); });
          CHECK(got == one);
        }
        std::vector<float> inplace = src;  // dst aliasing src
        softmax_f32(isa, rows, cols, inplace.data(), inplace.data());
        CHECK(inplace == one);
      }
  }
}

TEST_CASE("Res-Att gate: every engine matches the reference") {
  uint32_t seed = 990;
  for (Isa isa : kIsas) {
    if (!cpu_supports(isa)) continue;
    for (int64_t count : {1, 7, 8, 15, 16, 17, 512, 4096 + 3})
      for (bool with_shortcut : {true, false}) {
        const auto sc = random_floats(size_t(count), ++seed), h = random_floats(size_t(count), ++seed);
        const auto g = random_floats(size_t(count), ++seed, 0.f, 1.f);
        const float* shortcut = with_shortcut ? sc.data() : nullptr;
        std::vector<float> want(static_cast<size_t>(count));
        gate_f32_ref(count, shortcut, h.data(), g.data(), want.data());
        CAPTURE(std::string(isa_name(isa))); CAPTURE(count); CAPTURE(with_shortcut);
        std::vector<float> one(want.size(), 777.f);
        gate_f32(isa, count, shortcut, h.data(), g.data(), one.data());
        CHECK(max_rel_error(one.data(), want.data(), want.size()) <= kKernelRelTolerance);
        if (!with_shortcut) CHECK(one == want);
        for (int threads : {2, 3}) {
          std::vector<float> got(want.size(), 777.f);
          for_each_share(threads, [&](const ThreadSplit& t) { gate_f32(isa, count, shortcut, h.data(), g.data(), got.data(), t); });
          CHECK(got == one);
        }
        std::vector<float> x = sc;  // dst aliasing the shortcut, as P runs it
        gate_f32(isa, count, with_shortcut ? x.data() : nullptr, h.data(), g.data(), x.data());
        CHECK(x == one);
      }
  }
}
}

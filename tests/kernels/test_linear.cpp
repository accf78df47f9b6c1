// The linear panel engines against linear_f32_ref: batch 1..9 and 32 (every row-tile size),
// feature tails around the 16-lane half and 32-column panel, residual and the activations; and
// the same bits when panels are claimed by another thread.
#include <doctest/doctest.h>

#include <vector>

#include "kernels/cpu_features.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/work_claims.h"
#include "tests/kernels/kernel_test_util.h"

using namespace m2d;
using namespace m2d_test;

TEST_SUITE("kernels") {
TEST_CASE("linear: panels on every engine match the reference") {
  uint32_t seed = 300;
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) {
      MESSAGE("skipped " << isa_name(isa));
      continue;
    }
    for (int n : {1, 2, 3, 5, 8, 9, 32})
      for (int out : {1, 15, 16, 17, 33, 64})
        for (Activation act : {Activation::none, Activation::relu, Activation::sigmoid}) {
          const int in = 37 + n;
          const LinearShape s{n, in, out};
          const auto src = random_floats(size_t(n) * in, ++seed);
          const auto w = random_floats(size_t(out) * in, ++seed);
          const auto bias = random_floats(out, ++seed);
          const auto residual = random_floats(size_t(n) * out, ++seed);
          const float* res = act == Activation::relu ? residual.data() : nullptr;
          std::vector<float> want(size_t(n) * out), got(size_t(n) * out, -777.f);
          linear_f32_ref(s, {src.data(), w.data(), bias.data(), res, want.data(), act});
          AlignedFloats packed = aligned_floats(linear_packed_floats(in, out));
          linear_pack_out_in(in, out, w.data(), packed.get());
          for_each_share(2, [&](const ThreadSplit& t) {
            linear_f32_panels(isa, s, {src.data(), packed.get(), bias.data(), res, got.data(), act}, t);
          });
          CAPTURE(isa_name(isa)); CAPTURE(n); CAPTURE(in); CAPTURE(out); CAPTURE(int(act));
          CHECK(max_rel_error(got.data(), want.data(), want.size()) <= kKernelRelTolerance);
        }
  }
}

TEST_CASE("linear: panels another thread took over (work claims, leave 0) give the same bits") {
  // for_each_share runs the last thread first: with claims it takes every panel of the other
  // shares, so most panels run on the "wrong" thread.
  uint32_t seed = 700;
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) continue;
    for (int n : {1, 8, 9})
      for (int out : {16, 100, 1101}) {
        const LinearShape s{n, 64, out};
        const auto src = random_floats(size_t(n) * s.in, ++seed);
        const auto w = random_floats(size_t(out) * s.in, ++seed);
        const auto bias = random_floats(out, ++seed);
        AlignedFloats packed = aligned_floats(linear_packed_floats(s.in, out));
        linear_pack_out_in(s.in, out, w.data(), packed.get());
        const LinearArgs base{src.data(), packed.get(), bias.data(), nullptr, nullptr, Activation::relu};
        for (int threads : {2, 3}) {
          std::vector<float> fixed(size_t(n) * out, -777.f), taken(size_t(n) * out, -777.f);
          LinearArgs a = base;
          a.dst = fixed.data();
          for_each_share(threads, [&](const ThreadSplit& t) { linear_f32_panels(isa, s, a, t); });
          WorkClaims claims;
          a.dst = taken.data();
          for_each_share(threads, [&](ThreadSplit t) {
            t.claims = &claims;
            linear_f32_panels(isa, s, a, t);
          });
          CAPTURE(isa_name(isa)); CAPTURE(n); CAPTURE(out); CAPTURE(threads);
          CHECK(taken == fixed);
        }
      }
  }
}

}

// Every conv2d variant against conv2d_f32_nchw_ref, at the edges of the 8x32 tile and the K
// chunk, both strides the graph uses, padding, batch folding across images, residual and ReLU,
// and 1- and 2-way thread splits. Variants the CPU can't run are skipped, not failed.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <ostream>
#include <string>
#include <vector>

#include "common/error.h"
#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/work_claims.h"
#include "kernels/cpu_features.h"
#include "kernels/maxpool2d/maxpool2d_fast.h"
#include "tests/kernels/kernel_test_util.h"

namespace m2d {
inline std::ostream& operator<<(std::ostream& os, const Conv2dShape& s) {
  return os << "n=" << s.n << " c_in=" << s.c_in << " h=" << s.h << " w=" << s.w << " c_out=" << s.c_out
            << " k=" << s.kh << "x" << s.kw << " stride=" << s.stride << " pad=" << s.pad;
}
}  // namespace m2d

namespace {

using namespace m2d;
using namespace m2d_test;

struct Case {
  Conv2dShape shape;
  bool residual;
  Activation act;
};

std::vector<Case> edge_cases() {
  std::vector<Case> cases;
  // c_out around the 8-row block, out_w around the 16-lane half and 32-column panel.
  for (int c_out : {1, 7, 8, 9, 17})
    for (int w : {15, 16, 17, 33}) cases.push_back({{1, 3, 5, w, c_out, 1, 1, 1, 0}, c_out % 2 == 1, Activation::relu});
  // 3x3 pad 1 stride 1 and 2, images folded in panels.
  for (int stride : {1, 2})
    for (int hw : {4, 8, 9, 16}) {
      cases.push_back({{3, 30, hw, hw, 12, 3, 3, stride, 1}, true, Activation::relu});
      cases.push_back({{2, 5, hw, hw + 3, 16, 3, 3, stride, 1}, false, Activation::none});
    }
  // The stem (7x7 stride 2 pad 3, 1 channel), 1x1 stride 2 projections, no-pad 3x3, a wide 1x1.
  cases.push_back({{2, 1, 32, 32, 16, 7, 7, 2, 3}, false, Activation::relu});
  cases.push_back({{2, 24, 8, 8, 40, 1, 1, 2, 0}, false, Activation::none});
  cases.push_back({{1, 6, 10, 7, 9, 3, 3, 1, 0}, true, Activation::sigmoid});
  cases.push_back({{2, 300, 4, 4, 24, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 64, 32, 32, 64, 1, 1, 1, 0}, true, Activation::relu});
  // K past one chunk (kGemmKc = 4608: the partial sums go through the panel buffer), wide and
  // narrow panels.
  cases.push_back({{2, 4700, 4, 4, 9, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 520, 4, 4, 17, 3, 3, 1, 1}, false, Activation::none});
  // Narrow panels (<= 16 columns: the 16-column microkernels), odd and even block counts, K
  // below and above avx512_micro::kNarrowPairMinK (one row block per call / pairs); a stride-2
  // projection on a 32x32 plane (the prefetching path).
  cases.push_back({{1, 600, 4, 4, 24, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 2100, 4, 4, 24, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 240, 4, 4, 16, 3, 3, 1, 1}, false, Activation::none});
  // Narrow panels stored from registers with fewer than 16 columns (3x3 planes: 9 lanes; the 1x1
  // ones read B in place from src, masked), and a narrow 1x1 whose channel tail keeps packing.
  cases.push_back({{1, 50, 4, 4, 20, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 30, 3, 3, 16, 1, 1, 1, 0}, true, Activation::relu});
  cases.push_back({{1, 40, 5, 5, 24, 3, 3, 2, 1}, true, Activation::none});
  cases.push_back({{1, 70, 4, 4, 17, 3, 3, 1, 1}, false, Activation::none});
  cases.push_back({{1, 60, 8, 8, 16, 3, 3, 2, 1}, true, Activation::relu});
  cases.push_back({{2, 20, 32, 32, 12, 1, 1, 2, 0}, false, Activation::relu});
  // Stride-2 windows (pack_b_stride2): 16-wide output rows (a segment per half, lane 15's kx = 2
  // at the row's end), 20- and 12-wide ones (segments crossing the halves, padding columns on
  // both sides, odd input widths), 17-wide 1x1 ones, images folded in panels.
  cases.push_back({{2, 7, 32, 32, 9, 3, 3, 2, 1}, true, Activation::relu});
  cases.push_back({{1, 5, 16, 40, 8, 3, 3, 2, 1}, false, Activation::none});
  cases.push_back({{2, 4, 15, 23, 16, 3, 3, 2, 1}, true, Activation::none});
  cases.push_back({{3, 6, 34, 34, 10, 1, 1, 2, 0}, false, Activation::relu});
  // One input channel (the single-channel engine, conv2d_mono.h): the stem's 7x7 s2 p3 at its
  // size and on a plane whose output row is not a multiple of the 32-column tile (43 -> 22
  // columns, odd rows), stride 1, a kernel wider than its pad allows on one side, c_out tails,
  // every epilogue feature.
  cases.push_back({{1, 1, 128, 128, 64, 7, 7, 2, 3}, false, Activation::relu});
  cases.push_back({{3, 1, 37, 43, 13, 7, 7, 2, 3}, true, Activation::relu});
  cases.push_back({{2, 1, 20, 70, 9, 3, 3, 1, 1}, true, Activation::sigmoid});
  cases.push_back({{1, 1, 9, 40, 8, 5, 2, 2, 0}, false, Activation::none});
  cases.push_back({{2, 1, 11, 33, 17, 4, 4, 2, 1}, true, Activation::none});
  // Full 32-column panels straight from registers (micro_8x32_direct), a partial last block, and
  // every epilogue feature on that path.
  cases.push_back({{2, 5, 6, 16, 12, 3, 3, 1, 1}, true, Activation::sigmoid});
  cases.push_back({{1, 9, 4, 32, 16, 1, 1, 1, 0}, true, Activation::none});
  // Winograd F(2x2, 3x3) (3x3 s1 p1, even planes >= 8x8): tile rows of 16, 8 and 4 tiles per
  // half (32-, 16- and 8-wide planes), rectangular planes whose tile rows straddle the halves,
  // a 64-wide plane (two panels per tile row), channel tails, one and three images.
  for (const Conv2dShape ws : {Conv2dShape{1, 3, 8, 8, 8, 3, 3, 1, 1}, Conv2dShape{3, 17, 8, 8, 9, 3, 3, 1, 1},
                               Conv2dShape{2, 8, 16, 16, 24, 3, 3, 1, 1}, Conv2dShape{1, 5, 32, 32, 7, 3, 3, 1, 1},
                               Conv2dShape{2, 6, 10, 12, 16, 3, 3, 1, 1}, Conv2dShape{1, 4, 12, 20, 8, 3, 3, 1, 1},
                               Conv2dShape{1, 3, 64, 64, 8, 3, 3, 1, 1}, Conv2dShape{2, 33, 8, 14, 17, 3, 3, 1, 1}}) {
    cases.push_back({ws, true, Activation::relu});
    cases.push_back({ws, false, ws.n == 2 ? Activation::sigmoid : Activation::none});
  }
  // Winograd F(4x4, 3x3) (planes in multiples of 4, >= 16x16, c_in <= 128): tile rows of 4, 5, 6,
  // 8 and 12 tiles (rows that straddle the 16-lane halves, several rows per half), a narrow panel
  // (one 16x16 image: 16 tiles), E's stage-0 and stage-1 shapes at full depth, D1.6's 64-wide
  // plane (prefetching), channel tails, images folded in panels. Sigmoid only on the shallow
  // ones: on K = 1152 the pre-activations reach +-30, the sigmoid saturates, and the measure
  // (error over the output's scale, <= 1) would compare a pre-activation error with 1/30 of its
  // scale (F(2x2) then reads 6.9e-6, F(4x4) 2.9e-5; with ReLU 2.7e-6 and 3.2e-6 on that shape).
  for (const Conv2dShape ws : {Conv2dShape{1, 9, 16, 24, 8, 3, 3, 1, 1}, Conv2dShape{3, 7, 20, 20, 11, 3, 3, 1, 1},
                               Conv2dShape{1, 16, 16, 16, 24, 3, 3, 1, 1}, Conv2dShape{2, 5, 16, 48, 9, 3, 3, 1, 1},
                               Conv2dShape{1, 64, 32, 32, 64, 3, 3, 1, 1}, Conv2dShape{2, 128, 16, 16, 128, 3, 3, 1, 1},
                               Conv2dShape{1, 4, 64, 64, 8, 3, 3, 1, 1}, Conv2dShape{2, 3, 24, 16, 17, 3, 3, 1, 1}}) {
    cases.push_back({ws, true, Activation::relu});
    cases.push_back({ws, false, ws.n == 2 && ws.c_in <= 16 ? Activation::sigmoid : Activation::none});
  }
  return cases;
}

std::vector<float> run_variant(const Conv2dVariant& v, const Case& c, int threads, const std::vector<float>& src,
                               const std::vector<float>& oihw, const std::vector<float>& bias,
                               const std::vector<float>& residual, WorkClaims* claims = nullptr) {
  const Conv2dShape& s = c.shape;
  const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
  AlignedFloats packed = aligned_floats(conv2d_packed_floats(v, s));
  conv2d_pack(v, s, oihw.data(), packed.get());
  const size_t scratch_floats = conv2d_scratch_floats(v, s);
  AlignedFloats scratch = aligned_floats(scratch_floats + 16);
  std::vector<float> dst(out, -777.f);
  Conv2dArgs a{src.data(), packed.get(), bias.data(), c.residual ? residual.data() : nullptr, dst.data(), c.act};
  for_each_share(threads, [&](ThreadSplit t) {
    t.claims = claims;
    v.run(s, a, t, scratch.get());
  });
  return dst;
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("conv2d: every variant matches the reference") {
  uint32_t seed = 1;
  for (const Conv2dVariant& v : conv2d_variants()) {
    if (!cpu_supports(v.isa)) {
      MESSAGE("skipped " << v.name << " (this CPU or M2D_MAX_ISA stops at " << isa_name(best_isa()) << ")");
      continue;
    }
    for (const Case& c : edge_cases()) {
      const Conv2dShape& s = c.shape;
      if (!v.applies(s, nullptr)) continue;
      const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
      const auto src = random_floats(size_t(s.n) * s.c_in * s.h * s.w, ++seed);
      const auto oihw = random_floats(size_t(s.c_out) * s.c_in * s.kh * s.kw, ++seed);
      const auto bias = random_floats(s.c_out, ++seed);
      const auto residual = random_floats(out, ++seed);
      std::vector<float> want(out);
      conv2d_f32_nchw_ref(s, {src.data(), oihw.data(), bias.data(), c.residual ? residual.data() : nullptr,
                              want.data(), c.act});
      for (int threads : {1, 2}) {
        CAPTURE(v.name);
        CAPTURE(s);
        CAPTURE(c.residual);
        CAPTURE(int(c.act));
        CAPTURE(threads);
        const auto got = run_variant(v, c, threads, src, oihw, bias, residual);
        CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
      }
    }
  }
}

TEST_CASE("conv2d: an image's result does not depend on the batch or the thread split (bit for bit)") {
  // The graph's tests compare batches bit for bit: a batch-1 4x4 layer (one narrow panel, the
  // 16-column microkernels) must give exactly what the same image gives inside a batch of 3
  // (full 32-column panels), whatever the split.
  uint32_t seed = 500;
  for (const Conv2dVariant& v : conv2d_variants()) {
    if (!cpu_supports(v.isa) || v.layout == Conv2dLayout::oihw) continue;
    for (const Conv2dShape one : {Conv2dShape{1, 600, 4, 4, 40, 1, 1, 1, 0}, Conv2dShape{1, 70, 4, 4, 24, 3, 3, 1, 1},
                                  Conv2dShape{1, 2100, 4, 4, 24, 1, 1, 1, 0},
                                  Conv2dShape{1, 40, 8, 8, 24, 3, 3, 2, 1}, Conv2dShape{1, 1, 37, 43, 13, 7, 7, 2, 3},
                                  Conv2dShape{1, 20, 8, 8, 24, 3, 3, 1, 1},
                                  Conv2dShape{1, 12, 16, 16, 16, 3, 3, 1, 1}}) {
      if (!v.applies(one, nullptr)) continue;
      Conv2dShape three = one;
      three.n = 3;
      const size_t img_in = size_t(one.c_in) * one.h * one.w, img_out = size_t(one.c_out) * one.out_h() * one.out_w();
      const auto src3 = random_floats(3 * img_in, ++seed);
      const auto oihw = random_floats(size_t(one.c_out) * one.c_in * one.kh * one.kw, ++seed);
      const auto bias = random_floats(one.c_out, ++seed);
      const std::vector<float> src1(src3.begin() + img_in, src3.begin() + 2 * img_in);  // image 1 alone
      const std::vector<float> none;
      for (int threads : {1, 2}) {
        CAPTURE(v.name);
        CAPTURE(one);
        CAPTURE(threads);
        const auto got1 = run_variant(v, {one, false, Activation::relu}, threads, src1, oihw, bias, none);
        const auto got3 = run_variant(v, {three, false, Activation::relu}, threads, src3, oihw, bias, none);
        const auto got3_t1 = run_variant(v, {three, false, Activation::relu}, 1, src3, oihw, bias, none);
        size_t differ = 0;
        for (size_t i = 0; i < img_out; ++i) differ += got1[i] != got3[img_out + i];
        CHECK(differ == 0);
        CHECK(got3 == got3_t1);
      }
    }
  }
}

TEST_CASE("work claims: every item is run exactly once; others take from the back, leaving the owner `leave`") {
  for (int64_t leave : {0, 1}) {
    for (int threads : {2, 3, 5}) {
      for (int64_t n : {0, 1, 2, 3, 7, 16, 33}) {
        CAPTURE(leave);
        CAPTURE(threads);
        CAPTURE(n);
        WorkClaims claims;
        std::vector<int> runs(size_t(n), 0), by(size_t(n), -1);
        // One thread after the other, the last first: it runs its own items, then takes each other
        // range from the back down to its first `leave` items, which are all its owner finds.
        for_each_share(threads, [&](const ThreadSplit& t0) {
          ThreadSplit t = t0;
          t.claims = &claims;
          ClaimIterator it(t, n, leave);
          int64_t item = 0;
          while (it.next(&item)) {
            REQUIRE(item >= 0);
            REQUIRE(item < n);
            ++runs[size_t(item)];
            by[size_t(item)] = t.index;
          }
        });
        for (int64_t i = 0; i < n; ++i) CHECK(runs[size_t(i)] == 1);
        for (int r = 0; r + 1 < threads; ++r) {
          const IndexRange range = split_range(n, ThreadSplit{r, threads});
          for (int64_t i = range.begin; i < range.end; ++i)
            CHECK(by[size_t(i)] == (i - range.begin < leave ? r : threads - 1));  // threads - 1 ran first
        }
      }
    }
  }
}

TEST_CASE("conv2d: items another thread took over (work claims) give the same bits") {
  // for_each_share runs the last thread first: with claims it takes over all but one item of each
  // other share, so every engine that balances runs most of its items on the "wrong" thread.
  uint32_t seed = 900;
  for (const Conv2dVariant& v : conv2d_variants()) {
    if (!cpu_supports(v.isa) || v.layout == Conv2dLayout::oihw) continue;
    for (const Conv2dShape s : {Conv2dShape{1, 64, 16, 16, 64, 1, 1, 1, 0}, Conv2dShape{1, 70, 4, 4, 24, 3, 3, 1, 1},
                                Conv2dShape{1, 600, 4, 4, 40, 1, 1, 1, 0}, Conv2dShape{2, 20, 8, 8, 24, 3, 3, 1, 1},
                                Conv2dShape{1, 40, 8, 8, 24, 3, 3, 2, 1}, Conv2dShape{1, 24, 16, 16, 40, 3, 3, 1, 1},
                                Conv2dShape{3, 16, 32, 32, 24, 3, 3, 1, 1}, Conv2dShape{2, 1, 32, 40, 16, 7, 7, 2, 3}}) {
      if (!v.applies(s, nullptr)) continue;
      const size_t in = size_t(s.n) * s.c_in * s.h * s.w, out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
      const auto src = random_floats(in, ++seed);
      const auto oihw = random_floats(size_t(s.c_out) * s.c_in * s.kh * s.kw, ++seed);
      const auto bias = random_floats(s.c_out, ++seed);
      const auto residual = random_floats(out, ++seed);
      for (int threads : {2, 3}) {
        CAPTURE(v.name);
        CAPTURE(s);
        CAPTURE(threads);
        const Case c{s, true, Activation::relu};
        const auto fixed = run_variant(v, c, threads, src, oihw, bias, residual);
        WorkClaims claims;
        const auto taken = run_variant(v, c, threads, src, oihw, bias, residual, &claims);
        CHECK(taken == fixed);
        CHECK(run_variant(v, c, 1, src, oihw, bias, residual) == fixed);
      }
    }
  }
}

TEST_CASE("conv2d: the single-channel engine is bit-equal to its scalar twin") {
  // Same phase rows, same taps in the same order, fused multiply-adds in both: any difference is
  // a wrong offset, lane or mask, not rounding.
  const Conv2dVariant* twin = conv2d_find("conv2d_f32_mono_scalar");
  REQUIRE(twin != nullptr);
  uint32_t seed = 900;
  for (const Conv2dVariant& v : conv2d_variants()) {
    if (!cpu_supports(v.isa) || v.applies != twin->applies || &v == twin) continue;
    for (const Case& c : edge_cases()) {
      const Conv2dShape& s = c.shape;
      if (!v.applies(s, nullptr)) continue;
      const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
      const auto src = random_floats(size_t(s.n) * s.h * s.w, ++seed);
      const auto oihw = random_floats(size_t(s.c_out) * s.kh * s.kw, ++seed);
      const auto bias = random_floats(s.c_out, ++seed);
      const auto residual = random_floats(out, ++seed);
      for (int threads : {1, 2}) {
        CAPTURE(v.name);
        CAPTURE(s);
        CAPTURE(threads);
        CHECK(run_variant(v, c, threads, src, oihw, bias, residual) ==
              run_variant(*twin, c, 1, src, oihw, bias, residual));
      }
    }
  }
}

TEST_CASE("conv2d: the stem fused with its max-pool equals the two in turn (bit for bit)") {
#if M2D_HAS_AVX512
  if (!cpu_supports(Isa::avx512)) return;
  uint32_t seed = 1200;
  // E's stem at batch 1 and 2, a 5x5 stride-2 one on a 40x128 plane (64 columns: two tiles per
  // row), stride 1, no activation (negative maxima), channel tails; 1-3 threads (a share's first
  // pooled row recomputes the convolution row before it).
  // Named members, not a structured binding: clang (the sanitizer build) cannot capture one in
  // a lambda before C++20.
  for (const auto& shape_act : {std::pair{Conv2dShape{1, 1, 128, 128, 64, 7, 7, 2, 3}, Activation::relu},
                               std::pair{Conv2dShape{2, 1, 128, 128, 64, 7, 7, 2, 3}, Activation::relu},
                               std::pair{Conv2dShape{3, 1, 40, 128, 12, 5, 5, 2, 2}, Activation::none},
                               std::pair{Conv2dShape{1, 1, 32, 64, 9, 3, 3, 1, 1}, Activation::relu}}) {
    const Conv2dShape& s = shape_act.first;
    const Activation act = shape_act.second;
    const Maxpool2dShape p{s.n, s.c_out, s.out_h(), s.out_w(), 3, 2, 1};
    REQUIRE(conv2d_mono_maxpool_applies(s, p, nullptr));
    const auto src = random_floats(size_t(s.n) * s.h * s.w, ++seed);
    const auto oihw = random_floats(size_t(s.c_out) * s.kh * s.kw, ++seed);
    const auto bias = random_floats(s.c_out, ++seed);
    const size_t conv_out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
    const size_t pooled = size_t(s.n) * s.c_out * p.out_h() * p.out_w();
    AlignedFloats packed = aligned_floats(gemm_packed_floats(s.c_out, int64_t(s.kh) * s.kw));
    gemm_pack_oihw(s.c_out, int64_t(s.kh) * s.kw, oihw.data(), packed.get());
    AlignedFloats scratch = aligned_floats(conv2d_mono_maxpool_scratch_floats(s) + 16);
    // The reference pair, for the error, and the fast pair, for the bits.
    std::vector<float> conv_ref(conv_out), want(pooled);
    conv2d_f32_nchw_ref(s, {src.data(), oihw.data(), bias.data(), nullptr, conv_ref.data(), act});
    maxpool2d_f32_nchw_ref(p, {conv_ref.data(), want.data()});
    std::vector<float> conv_fast(conv_out), two_pass(pooled, -5.f);
    for_each_share(2, [&](const ThreadSplit& t) {
      conv2d_f32_mono_avx512(s, {src.data(), packed.get(), bias.data(), nullptr, conv_fast.data(), act}, t, scratch.get());
    });
    for_each_share(2, [&](const ThreadSplit& t) { maxpool2d_f32_3x3s2_avx512(p, {conv_fast.data(), two_pass.data()}, t); });
    for (int threads : {1, 2, 3}) {
      CAPTURE(s);
      CAPTURE(threads);
      std::vector<float> fused(pooled, -7.f);
      for_each_share(threads, [&](const ThreadSplit& t) {
        conv2d_f32_mono_maxpool_avx512(s, {src.data(), packed.get(), bias.data(), nullptr, fused.data(), act}, t,
                                       scratch.get());
      });
      CHECK(fused == two_pass);
      CHECK(max_rel_error(fused.data(), want.data(), pooled) <= kKernelRelTolerance);
      // Pooled rows claimed by another thread (taken from the back, in descending order).
      WorkClaims claims;
      std::vector<float> taken(pooled, -7.f);
      for_each_share(threads, [&](ThreadSplit t) {
        t.claims = &claims;
        conv2d_f32_mono_maxpool_avx512(s, {src.data(), packed.get(), bias.data(), nullptr, taken.data(), act}, t,
                                       scratch.get());
      });
      CHECK(taken == two_pass);
    }
  }
  // NaNs in the input (no activation, so they reach the pool): both take the maxima in the same
  // order (maxpool_row_avx512.h), so even which windows come out NaN agrees, bit for bit.
  {
    const Conv2dShape s{2, 1, 40, 64, 8, 5, 5, 2, 2};
    const Maxpool2dShape p{s.n, s.c_out, s.out_h(), s.out_w(), 3, 2, 1};
    auto src = random_floats(size_t(s.n) * s.h * s.w, 1300);
    for (size_t i : {size_t(5), size_t(700), size_t(1999), size_t(3000), size_t(5050)}) src[i] = std::nanf("");
    const auto oihw = random_floats(size_t(s.c_out) * s.kh * s.kw, 1301);
    const auto bias = random_floats(s.c_out, 1302);
    const size_t conv_out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
    const size_t pooled = size_t(s.n) * s.c_out * p.out_h() * p.out_w();
    AlignedFloats packed = aligned_floats(gemm_packed_floats(s.c_out, int64_t(s.kh) * s.kw));
    gemm_pack_oihw(s.c_out, int64_t(s.kh) * s.kw, oihw.data(), packed.get());
    AlignedFloats scratch = aligned_floats(conv2d_mono_maxpool_scratch_floats(s) + 16);
    std::vector<float> conv_fast(conv_out), two_pass(pooled, -5.f), fused(pooled, -7.f);
    const Activation act = Activation::none;
    for_each_share(2, [&](const ThreadSplit& t) {
      conv2d_f32_mono_avx512(s, {src.data(), packed.get(), bias.data(), nullptr, conv_fast.data(), act}, t, scratch.get());
    });
    for_each_share(2, [&](const ThreadSplit& t) { maxpool2d_f32_3x3s2_avx512(p, {conv_fast.data(), two_pass.data()}, t); });
    for_each_share(2, [&](const ThreadSplit& t) {
      conv2d_f32_mono_maxpool_avx512(s, {src.data(), packed.get(), bias.data(), nullptr, fused.data(), act}, t,
                                     scratch.get());
    });
    size_t nans = 0;
    for (float v : fused) nans += std::isnan(v);
    CHECK(nans > 0);
    CHECK(std::memcmp(fused.data(), two_pass.data(), pooled * sizeof(float)) == 0);
  }
#endif
}

TEST_CASE("conv2d: selection honours the ISA cap and rejects invalid shapes") {
  const Conv2dShape s{1, 8, 16, 16, 16, 3, 3, 1, 1};
  CHECK(conv2d_select(s, Isa::scalar).isa == Isa::scalar);
  const Conv2dVariant& best = conv2d_select(s, Isa::avx512);
  CHECK(int(best.isa) <= int(best_isa()));
  CHECK(conv2d_find(best.name) == &best);
  CHECK_THROWS_AS(conv2d_select({1, 8, 2, 2, 16, 7, 7, 1, 0}, Isa::avx512), Error);
  CHECK_THROWS_AS(conv2d_select({0, 8, 16, 16, 16, 3, 3, 1, 1}, Isa::avx512), Error);
}
}

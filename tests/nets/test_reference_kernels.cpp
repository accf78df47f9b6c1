// The reference kernels against hand-checked cases and direct formulas; the transposed
// convolutions as adjoints of the plain ones (<conv(x), y> = <x, convT(y)>).
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "kernels/conv1d/conv1d.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/conv_transpose1d/conv_transpose1d.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"
#include "kernels/eltwise/eltwise.h"
#include "kernels/linear/linear.h"
#include "kernels/maxpool2d/maxpool2d.h"
#include "kernels/mean/mean.h"

namespace {

using m2d::Activation;

std::vector<float> random_vec(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(-1.f, 1.f);
  std::vector<float> v(n);
  for (float& x : v) x = d(rng);
  return v;
}

double dot(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += double(a[i]) * b[i];
  return s;
}

// conv2d by its definition, in double.
std::vector<double> conv2d_direct(const m2d::Conv2dShape& s, const std::vector<float>& x, const std::vector<float>& w,
                                  const std::vector<float>& b, const std::vector<float>& res, Activation act) {
  const int oh = s.out_h(), ow = s.out_w();
  std::vector<double> y(size_t(s.n) * s.c_out * oh * ow);
  for (int n = 0; n < s.n; ++n)
    for (int co = 0; co < s.c_out; ++co)
      for (int oy = 0; oy < oh; ++oy)
        for (int ox = 0; ox < ow; ++ox) {
          double acc = b.empty() ? 0 : b[co];
          for (int ci = 0; ci < s.c_in; ++ci)
            for (int ky = 0; ky < s.kh; ++ky)
              for (int kx = 0; kx < s.kw; ++kx) {
                const int iy = oy * s.stride - s.pad + ky, ix = ox * s.stride - s.pad + kx;
                if (iy < 0 || iy >= s.h || ix < 0 || ix >= s.w) continue;
                acc += double(x[((size_t(n) * s.c_in + ci) * s.h + iy) * s.w + ix]) *
                       w[((size_t(co) * s.c_in + ci) * s.kh + ky) * s.kw + kx];
              }
          const size_t i = ((size_t(n) * s.c_out + co) * oh + oy) * ow + ox;
          if (!res.empty()) acc += res[i];
          if (act == Activation::relu) acc = acc > 0 ? acc : 0;
          if (act == Activation::sigmoid) acc = 1 / (1 + std::exp(-acc));
          y[i] = acc;
        }
  return y;
}

}  // namespace

TEST_SUITE("nets") {
TEST_CASE("conv2d ref: a 2x2 box filter over a 3x3 ramp, by hand") {
  // x = 1..9 row-major; a 2x2 kernel of ones, stride 1, pad 0 sums each 2x2 window.
  std::vector<float> x = {1, 2, 3, 4, 5, 6, 7, 8, 9}, w = {1, 1, 1, 1}, bias = {0.5f}, y(4);
  m2d::conv2d_f32_nchw_ref({1, 1, 3, 3, 1, 2, 2, 1, 0}, {x.data(), w.data(), bias.data(), nullptr, y.data(), Activation::none});
  CHECK(y == std::vector<float>{12.5f, 16.5f, 24.5f, 28.5f});
  // pad 1, stride 2: windows at (-1,-1), (-1,1), (1,-1), (1,1).
  std::vector<float> y2(4);
  m2d::conv2d_f32_nchw_ref({1, 1, 3, 3, 1, 2, 2, 2, 1}, {x.data(), w.data(), nullptr, nullptr, y2.data(), Activation::none});
  CHECK(y2 == std::vector<float>{1, 2 + 3, 4 + 7, 5 + 6 + 8 + 9});
}

TEST_CASE("conv2d ref: equals the definition for strides, pads, bias, residual and activations") {
  const m2d::Conv2dShape shapes[] = {
      {2, 3, 9, 7, 4, 3, 3, 1, 1}, {1, 2, 10, 11, 3, 3, 3, 2, 1}, {2, 1, 16, 16, 5, 7, 7, 2, 3},
      {1, 6, 5, 5, 7, 1, 1, 1, 0}, {3, 4, 8, 6, 2, 1, 1, 2, 0},   {1, 2, 4, 4, 3, 3, 3, 1, 0},
  };
  uint32_t seed = 1;
  for (const m2d::Conv2dShape& s : shapes)
    for (Activation act : {Activation::none, Activation::relu, Activation::sigmoid})
      for (bool with_res : {false, true}) {
        CAPTURE(s.n); CAPTURE(s.c_in); CAPTURE(s.h); CAPTURE(s.w); CAPTURE(s.c_out); CAPTURE(s.kh);
        CAPTURE(s.stride); CAPTURE(s.pad); CAPTURE(int(act)); CAPTURE(with_res);
        const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
        auto x = random_vec(size_t(s.n) * s.c_in * s.h * s.w, seed++);
        auto w = random_vec(size_t(s.c_out) * s.c_in * s.kh * s.kw, seed++);
        auto b = random_vec(size_t(s.c_out), seed++);
        auto res = with_res ? random_vec(out, seed++) : std::vector<float>();
        std::vector<float> y(out);
        m2d::conv2d_f32_nchw_ref(s, {x.data(), w.data(), b.data(), with_res ? res.data() : nullptr, y.data(), act});
        auto want = conv2d_direct(s, x, w, b, res, act);
        for (size_t i = 0; i < out; ++i) REQUIRE(y[i] == doctest::Approx(want[i]).epsilon(1e-5));
      }
}

TEST_CASE("conv_transpose2d ref: the adjoint of conv2d") {
  // (h + 2p - k) divisible by the stride, so convT maps conv's output size back to h exactly.
  struct Case { int n, c_in, h, w, c_out, k, stride, pad; };
  const Case cases[] = {{1, 3, 8, 8, 4, 4, 2, 1}, {2, 2, 7, 5, 3, 3, 1, 1}, {1, 4, 4, 4, 2, 4, 1, 0},
                        {1, 2, 9, 9, 3, 3, 2, 1}, {2, 5, 6, 6, 2, 2, 2, 0}};
  uint32_t seed = 100;
  for (const Case& c : cases) {
    CAPTURE(c.c_in); CAPTURE(c.h); CAPTURE(c.k); CAPTURE(c.stride); CAPTURE(c.pad);
    const m2d::Conv2dShape cs{c.n, c.c_in, c.h, c.w, c.c_out, c.k, c.k, c.stride, c.pad};
    const m2d::ConvTranspose2dShape ts{c.n, c.c_out, cs.out_h(), cs.out_w(), c.c_in, c.k, c.stride, c.pad};
    REQUIRE(ts.out_h() == c.h);
    REQUIRE(ts.out_w() == c.w);
    // The same array is conv's [c_out][c_in][k][k] and convT's [c_in'=c_out][c_out'=c_in][k][k].
    auto w = random_vec(size_t(c.c_out) * c.c_in * c.k * c.k, seed++);
    auto x = random_vec(size_t(c.n) * c.c_in * c.h * c.w, seed++);
    auto y = random_vec(size_t(c.n) * c.c_out * cs.out_h() * cs.out_w(), seed++);
    std::vector<float> cx(y.size()), ty(x.size());
    m2d::conv2d_f32_nchw_ref(cs, {x.data(), w.data(), nullptr, nullptr, cx.data(), Activation::none});
    m2d::conv_transpose2d_f32_nchw_ref(ts, {y.data(), w.data(), nullptr, ty.data(), Activation::none});
    CHECK(dot(cx, y) == doctest::Approx(dot(x, ty)).epsilon(1e-5));
  }
}

TEST_CASE("conv_transpose2d ref: one pixel through a 4x4 stride-1 kernel is the kernel, plus bias") {
  std::vector<float> x = {2.f}, w(16), b = {1.f}, y(16);
  for (int i = 0; i < 16; ++i) w[size_t(i)] = float(i);
  m2d::conv_transpose2d_f32_nchw_ref({1, 1, 1, 1, 1, 4, 1, 0}, {x.data(), w.data(), b.data(), y.data(), Activation::none});
  for (int i = 0; i < 16; ++i) CHECK(y[size_t(i)] == 2.f * i + 1.f);
  // stride 2, pad 1, k 4 on a 1x2 image: a 2x4 output, one column cropped each side.
  std::vector<float> x2 = {1.f, 10.f}, w2(16, 0.f), y2(2 * 4);
  w2[1 * 4 + 0] = 1.f;  // tap (ky=1, kx=0) only
  m2d::conv_transpose2d_f32_nchw_ref({1, 1, 1, 2, 1, 4, 2, 1}, {x2.data(), w2.data(), nullptr, y2.data(), Activation::none});
  // oy = 0*2 - 1 + 1 = 0; ox = ix*2 - 1 + 0: ix=0 -> -1 (cropped), ix=1 -> 1.
  CHECK(y2[0 * 4 + 1] == 10.f);
  float total = 0;
  for (float v : y2) total += v;
  CHECK(total == 10.f);
}

TEST_CASE("conv_transpose1d ref: the adjoint of conv1d, and D2's doubling step by hand") {
  struct Case { int n, c_in, w, c_out, k, stride, pad; };
  const Case cases[] = {{1, 3, 8, 2, 2, 2, 0}, {2, 4, 9, 3, 3, 2, 1}, {1, 2, 5, 5, 3, 1, 1}};
  uint32_t seed = 200;
  for (const Case& c : cases) {
    const m2d::Conv1dShape cs{c.n, c.c_in, c.w, c.c_out, c.k, c.stride, c.pad};
    const m2d::ConvTranspose1dShape ts{c.n, c.c_out, cs.out_w(), c.c_in, c.k, c.stride, c.pad};
    REQUIRE(ts.out_w() == c.w);
    auto w = random_vec(size_t(c.c_out) * c.c_in * c.k, seed++);
    auto x = random_vec(size_t(c.n) * c.c_in * c.w, seed++);
    auto y = random_vec(size_t(c.n) * c.c_out * cs.out_w(), seed++);
    std::vector<float> cx(y.size()), ty(x.size());
    m2d::conv1d_f32_ncw_ref(cs, {x.data(), w.data(), nullptr, cx.data(), Activation::none});
    m2d::conv_transpose1d_f32_ncw_ref(ts, {y.data(), w.data(), nullptr, ty.data(), Activation::none});
    CHECK(dot(cx, y) == doctest::Approx(dot(x, ty)).epsilon(1e-5));
  }
  // k 2 stride 2: each input sample becomes the pair (x*w0, x*w1); then bias and ReLU.
  std::vector<float> x = {1.f, -2.f, 3.f}, w = {2.f, -1.f}, b = {0.5f}, y(6);
  m2d::conv_transpose1d_f32_ncw_ref({1, 1, 3, 1, 2, 2, 0}, {x.data(), w.data(), b.data(), y.data(), Activation::relu});
  CHECK(y == std::vector<float>{2.5f, 0.f, 0.f, 2.5f, 6.5f, 0.f});
}

TEST_CASE("conv1d ref: a 1x1 conv mixes channels per position") {
  // 2 channels x 3 positions -> 1 channel: 2*a - b + 1.
  std::vector<float> x = {1, 2, 3, 10, 20, 30}, w = {2, -1}, b = {1}, y(3);
  m2d::conv1d_f32_ncw_ref({1, 2, 3, 1, 1, 1, 0}, {x.data(), w.data(), b.data(), y.data(), Activation::none});
  CHECK(y == std::vector<float>{2 - 10 + 1, 4 - 20 + 1, 6 - 30 + 1});
}

TEST_CASE("linear ref: batch of 2, bias, residual, ReLU") {
  std::vector<float> x = {1, 2, 3, -1, 0, 1};           // [2][3]
  std::vector<float> w = {1, 0, 0, 0, 1, 1};            // [2][3]
  std::vector<float> b = {0.5f, -10.f}, res = {1, 1, 1, 1}, y(4);
  m2d::linear_f32_ref({2, 3, 2}, {x.data(), w.data(), b.data(), nullptr, y.data(), Activation::none});
  CHECK(y == std::vector<float>{1.5f, -5.f, -0.5f, -9.f});
  m2d::linear_f32_ref({2, 3, 2}, {x.data(), w.data(), b.data(), res.data(), y.data(), Activation::relu});
  CHECK(y == std::vector<float>{2.5f, 0.f, 0.5f, 0.f});
}

TEST_CASE("maxpool2d ref: 3x3/2 pad 1, padding never wins over negative values") {
  std::vector<float> x(16);
  for (int i = 0; i < 16; ++i) x[size_t(i)] = -100.f + float(i);  // all negative, increasing
  std::vector<float> y(4);
  m2d::maxpool2d_f32_nchw_ref({1, 1, 4, 4, 3, 2, 1}, {x.data(), y.data()});
  // windows centred on (0,0) (0,2) (2,0) (2,2): maxima at (1,1) (1,3) (3,1) (3,3).
  CHECK(y == std::vector<float>{-95.f, -93.f, -87.f, -85.f});
}

TEST_CASE("mean ref: over the innermost axis") {
  std::vector<float> x = {1, 2, 3, 4, 10, 20, 30, 40}, y(2);
  m2d::mean_f32_lastaxis_ref({2, 4}, {x.data(), y.data()});
  CHECK(y == std::vector<float>{2.5f, 25.f});
}

TEST_CASE("eltwise ref: sigmoid, softmax and the Res-Att gate") {
  std::vector<float> x = {0.f, 100.f, -100.f, std::log(3.f)}, y(4);
  m2d::activation_f32_ref(4, x.data(), y.data(), Activation::sigmoid);
  CHECK(y[0] == 0.5f);
  CHECK(y[1] == 1.f);
  CHECK(y[2] == doctest::Approx(0.f));
  CHECK(y[3] == doctest::Approx(0.75f));
  std::vector<float> logits = {1.f, 2.f, 3.f, 1000.f, 1000.f, 1000.f}, p(6);
  m2d::softmax_f32_ref(2, 3, logits.data(), p.data());
  const double e = std::exp(1.0), z = 1 + e + e * e;
  CHECK(p[0] == doctest::Approx(1 / z));
  CHECK(p[2] == doctest::Approx(e * e / z));
  for (int i = 3; i < 6; ++i) CHECK(p[size_t(i)] == doctest::Approx(1.0 / 3));
  std::vector<float> sc = {1, 2}, h = {3, 4}, g = {0.5f, 0.25f}, out(2);
  m2d::gate_f32_ref(2, sc.data(), h.data(), g.data(), out.data());
  CHECK(out == std::vector<float>{2.5f, 3.f});
  m2d::gate_f32_ref(2, nullptr, h.data(), g.data(), out.data());
  CHECK(out == std::vector<float>{1.5f, 1.f});
}
}

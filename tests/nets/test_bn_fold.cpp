// BN folding: a folded layer equals the layer followed by BatchNorm in inference mode.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <vector>

#include "common/error.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"
#include "kernels/linear/linear.h"
#include "nets/bn_fold.h"

namespace {

using m2d::Activation;

std::vector<float> uniform(size_t n, float lo, float hi, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = d(rng);
  return v;
}

m2d::BatchNormTensors random_bn(int c, uint32_t seed) {
  return {uniform(size_t(c), 0.5f, 1.5f, seed), uniform(size_t(c), -0.5f, 0.5f, seed + 1),
          uniform(size_t(c), -0.5f, 0.5f, seed + 2), uniform(size_t(c), 0.2f, 2.f, seed + 3)};
}

// y[n][c][plane] -> BN(y), in double, as torch's eval-mode BatchNorm.
std::vector<double> apply_bn(const std::vector<float>& y, int n, int c, size_t plane, const m2d::BatchNormTensors& bn) {
  std::vector<double> out(y.size());
  for (int i = 0; i < n; ++i)
    for (int ch = 0; ch < c; ++ch)
      for (size_t p = 0; p < plane; ++p) {
        const size_t k = (size_t(i) * c + ch) * plane + p;
        out[k] = (y[k] - double(bn.running_mean[ch])) / std::sqrt(double(bn.running_var[ch]) + 1e-5) * bn.weight[ch] +
                 bn.bias[ch];
      }
  return out;
}

}  // namespace

TEST_SUITE("nets") {
TEST_CASE("bn_fold: conv2d without bias, then BN == the folded conv2d") {
  const m2d::Conv2dShape s{2, 3, 6, 5, 4, 3, 3, 1, 1};
  const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
  auto x = uniform(size_t(s.n) * s.c_in * s.h * s.w, -1, 1, 1);
  auto w = uniform(size_t(s.c_out) * s.c_in * 9, -1, 1, 2);
  auto bn = random_bn(s.c_out, 3);
  std::vector<float> y(out), yf(out);
  m2d::conv2d_f32_nchw_ref(s, {x.data(), w.data(), nullptr, nullptr, y.data(), Activation::none});
  std::vector<float> wf = w, bf;
  m2d::fold_batchnorm("conv", wf, bf, 1, s.c_out, int64_t(s.c_in) * 9, bn);
  REQUIRE(bf.size() == size_t(s.c_out));
  m2d::conv2d_f32_nchw_ref(s, {x.data(), wf.data(), bf.data(), nullptr, yf.data(), Activation::none});
  auto want = apply_bn(y, s.n, s.c_out, size_t(s.out_h()) * s.out_w(), bn);
  for (size_t i = 0; i < out; ++i) REQUIRE(yf[i] == doctest::Approx(want[i]).epsilon(1e-5));
}

TEST_CASE("bn_fold: conv_transpose2d (output channel is the weight's second axis)") {
  const m2d::ConvTranspose2dShape s{1, 3, 4, 4, 5, 4, 2, 1};
  const size_t out = size_t(s.n) * s.c_out * s.out_h() * s.out_w();
  auto x = uniform(size_t(s.n) * s.c_in * s.h * s.w, -1, 1, 10);
  auto w = uniform(size_t(s.c_in) * s.c_out * 16, -1, 1, 11);
  auto bn = random_bn(s.c_out, 12);
  std::vector<float> y(out), yf(out);
  m2d::conv_transpose2d_f32_nchw_ref(s, {x.data(), w.data(), nullptr, y.data(), Activation::none});
  std::vector<float> wf = w, bf;
  m2d::fold_batchnorm("deconv", wf, bf, s.c_in, s.c_out, 16, bn);
  m2d::conv_transpose2d_f32_nchw_ref(s, {x.data(), wf.data(), bf.data(), yf.data(), Activation::none});
  auto want = apply_bn(y, s.n, s.c_out, size_t(s.out_h()) * s.out_w(), bn);
  for (size_t i = 0; i < out; ++i) REQUIRE(yf[i] == doctest::Approx(want[i]).epsilon(1e-5));
}

TEST_CASE("bn_fold: linear with bias, then BN1d == the folded linear") {
  const m2d::LinearShape s{3, 7, 5};
  auto x = uniform(size_t(s.n) * s.in, -1, 1, 20);
  auto w = uniform(size_t(s.out) * s.in, -1, 1, 21);
  auto b = uniform(size_t(s.out), -1, 1, 22);
  auto bn = random_bn(s.out, 23);
  std::vector<float> y(size_t(s.n) * s.out), yf(y.size());
  m2d::linear_f32_ref(s, {x.data(), w.data(), b.data(), nullptr, y.data(), Activation::none});
  std::vector<float> wf = w, bf = b;
  m2d::fold_batchnorm("fc", wf, bf, 1, s.out, s.in, bn);
  m2d::linear_f32_ref(s, {x.data(), wf.data(), bf.data(), nullptr, yf.data(), Activation::none});
  auto want = apply_bn(y, s.n, s.out, 1, bn);
  for (size_t i = 0; i < y.size(); ++i) REQUIRE(yf[i] == doctest::Approx(want[i]).epsilon(1e-5));
}

TEST_CASE("bn_fold: mismatched sizes and a non-positive variance are bad_file errors naming the layer") {
  std::vector<float> w(12, 1.f), b;
  auto bn = random_bn(3, 30);
  CHECK_THROWS_WITH_AS(m2d::fold_batchnorm("enc.conv", w, b, 1, 4, 3, bn), doctest::Contains("enc.conv"), m2d::Error);
  bn.running_var[1] = -1.f;
  try {
    m2d::fold_batchnorm("enc.conv", w, b, 1, 3, 4, bn);
    FAIL("accepted a negative running_var");
  } catch (const m2d::Error& e) {
    CHECK(e.status() == m2d::Status::bad_file);
    CHECK(std::string(e.what()).find("running_var[1]") != std::string::npos);
  }
}
}

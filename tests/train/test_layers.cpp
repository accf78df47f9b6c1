// Every layer's backward against central finite differences, in double (SPEC §2 P's layers).
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "grad_check.h"
#include "train/layers.h"

using namespace m2d::train;
using namespace m2d::train::testing;

namespace {
constexpr double kTol = 1e-4;  // relative, in double (issue 6)
}

TEST_CASE("linear: backward matches finite differences") {
  const int n = 5, in = 7, out = 4;
  std::vector<double> x = random_vector(n * in, 1), w = random_vector(out * in, 2), b = random_vector(out, 3);
  const std::vector<double> r = random_vector(n * out, 4);
  std::vector<double> y(n * out), scratch((in + out) * n);
  auto loss = [&] {
    linear_forward(n, in, out, x.data(), w.data(), b.data(), y.data(), scratch.data(), 1);
    return dot(r, y);
  };
  std::vector<double> dw(out * in), db(out), dx(n * in, 0.0);
  loss();
  linear_backward(n, in, out, x.data(), w.data(), r.data(), dw.data(), db.data(), dx.data(), false, 1);
  CHECK(rel_error(dw, numeric_grad(w, loss)) <= kTol);
  CHECK(rel_error(db, numeric_grad(b, loss)) <= kTol);
  CHECK(rel_error(dx, numeric_grad(x, loss)) <= kTol);
  // accumulate_dx adds to what is there.
  std::vector<double> dx2(n * in, 1.0);
  linear_backward(n, in, out, x.data(), w.data(), r.data(), dw.data(), db.data(), dx2.data(), true, 2);
  for (int i = 0; i < n * in; ++i) CHECK(dx2[i] == doctest::Approx(dx[i] + 1.0).epsilon(1e-12));
}

TEST_CASE("batchnorm (training mode, with and without ReLU): backward matches finite differences") {
  for (bool relu : {false, true}) {
    CAPTURE(relu);
    const int n = 6, c = 5;
    std::vector<double> x = random_vector(n * c, 10, 2.0), gamma = random_vector(c, 11), beta = random_vector(c, 12);
    for (int i = 0; i < n * c; ++i) x[i] += 3.0 * (i % c);  // per-feature offsets
    const std::vector<double> r = random_vector(n * c, 13);
    std::vector<double> y(n * c), xhat(n * c), rstd(c);
    auto loss = [&] {
      batchnorm_train_forward<double>(n, c, x.data(), gamma.data(), beta.data(), y.data(), xhat.data(), rstd.data(),
                                      nullptr, nullptr, 0.1, relu, 1);
      return dot(r, y);
    };
    loss();
    std::vector<double> dy = r, dx(n * c), dg(c), dbeta(c);
    if (relu) relu_backward<double>(n * c, y.data(), dy.data());
    batchnorm_backward<double>(n, c, dy.data(), xhat.data(), rstd.data(), gamma.data(), dx.data(), dg.data(),
                               dbeta.data(), 1);
    CHECK(rel_error(dx, numeric_grad(x, loss)) <= kTol);
    CHECK(rel_error(dg, numeric_grad(gamma, loss)) <= kTol);
    CHECK(rel_error(dbeta, numeric_grad(beta, loss)) <= kTol);
  }
}

TEST_CASE("batchnorm: batch statistics, running-statistics update (unbiased variance, momentum 0.1)") {
  const int n = 4, c = 2;
  const std::vector<double> x = {1, 10, 2, 20, 3, 30, 6, 40};
  const std::vector<double> gamma = {1, 2}, beta = {0, 1};
  std::vector<double> y(n * c), xhat(n * c), rstd(c), rm = {1, 1}, rv = {2, 2};
  batchnorm_train_forward<double>(n, c, x.data(), gamma.data(), beta.data(), y.data(), xhat.data(), rstd.data(),
                                  rm.data(), rv.data(), 0.1, false, 1);
  // feature 0: mean 3, biased var 3.5, unbiased 14/3; feature 1: mean 25, biased 125, unbiased 500/3
  CHECK(rm[0] == doctest::Approx(0.9 * 1 + 0.1 * 3));
  CHECK(rv[0] == doctest::Approx(0.9 * 2 + 0.1 * 14.0 / 3));
  CHECK(rm[1] == doctest::Approx(0.9 * 1 + 0.1 * 25));
  CHECK(rv[1] == doctest::Approx(0.9 * 2 + 0.1 * 500.0 / 3));
  CHECK(y[0] == doctest::Approx((1 - 3) / std::sqrt(3.5 + 1e-5)));
  CHECK(y[7] == doctest::Approx(2 * (40 - 25) / std::sqrt(125 + 1e-5) + 1));
  // Eval mode with these running statistics.
  std::vector<double> ye(n * c);
  batchnorm_eval_forward<double>(n, c, x.data(), gamma.data(), beta.data(), rm.data(), rv.data(), ye.data(), false, 1);
  CHECK(ye[0] == doctest::Approx((1 - rm[0]) / std::sqrt(rv[0] + 1e-5)));
}

TEST_CASE("relu, sigmoid, the Res-Att gate and the residual add: backward matches finite differences") {
  for (bool shortcut : {true, false}) {
    CAPTURE(shortcut);
    const int count = 12;
    std::vector<double> x = random_vector(count, 20), h0 = random_vector(count, 21), g0 = random_vector(count, 22);
    const std::vector<double> r = random_vector(count, 23);
    std::vector<double> h(count), s(count), y(count);
    // y = x + relu(h0) ⊙ sigmoid(g0)
    auto loss = [&] {
      h = h0;
      relu_forward<double>(count, h.data());
      s = g0;
      sigmoid_forward<double>(count, s.data());
      gate_forward<double>(count, x.data(), h.data(), s.data(), y.data(), shortcut);
      return dot(r, y);
    };
    loss();
    std::vector<double> dh(count), dg(count);
    gate_backward<double>(count, r.data(), h.data(), s.data(), dh.data(), dg.data());
    relu_backward<double>(count, h.data(), dh.data());
    CHECK(rel_error(dh, numeric_grad(h0, loss)) <= kTol);
    CHECK(rel_error(dg, numeric_grad(g0, loss)) <= kTol);
    if (shortcut) CHECK(rel_error(r, numeric_grad(x, loss)) <= kTol);
  }
}

TEST_CASE("softmax cross-entropy: loss value and backward against finite differences") {
  const int n = 4, k = 6;
  std::vector<double> logits = random_vector(n * k, 30, 3.0);
  const std::vector<int32_t> labels = {0, 5, 2, 2};
  std::vector<double> probs(n * k);
  auto loss = [&] { return softmax_xent_forward<double>(n, k, logits.data(), labels.data(), probs.data(), 1); };
  const double l = loss();
  double expect = 0;
  for (int r = 0; r < n; ++r) expect -= std::log(probs[r * k + labels[r]]);
  CHECK(l == doctest::Approx(expect / n).epsilon(1e-12));
  std::vector<double> d(n * k);
  softmax_xent_backward<double>(n, k, probs.data(), labels.data(), d.data(), 1);
  CHECK(rel_error(d, numeric_grad(logits, loss)) <= kTol);
  // Huge logits stay finite.
  std::vector<double> big = {1000, 0, -1000, 0, 0, 0};
  const int32_t lab = 1;
  std::vector<double> pb(6);
  CHECK(std::isfinite(softmax_xent_forward<double>(1, 6, big.data(), &lab, pb.data(), 1)));
}

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "common/error.h"
#include "train/optimizer.h"

using namespace m2d::train;

TEST_CASE("Adam follows torch.optim.Adam (L2 weight decay, bias correction) step by step") {
  OptimizerConfig c;
  c.lr = 0.01;
  c.weight_decay = 0.1;
  const size_t n = 100000;  // more than one chunk, with a tail
  Optimizer<float> opt(c, n);
  std::vector<float> w(n), g(n);
  std::vector<double> wr(n), m(n, 0), v(n, 0);
  for (size_t i = 0; i < n; ++i) w[i] = wr[i] = std::sin(0.1 * i);
  for (int t = 1; t <= 3; ++t) {
    for (size_t i = 0; i < n; ++i) g[i] = static_cast<float>(std::cos(0.37 * i * t));
    opt.step(w.data(), g.data(), 2);
    for (size_t i = 0; i < n; ++i) {
      const double gi = g[i] + 0.1 * wr[i];
      m[i] = 0.9 * m[i] + 0.1 * gi;
      v[i] = 0.999 * v[i] + 0.001 * gi * gi;
      const double denom = std::sqrt(v[i]) / std::sqrt(1 - std::pow(0.999, t)) + 1e-8;
      wr[i] -= 0.01 / (1 - std::pow(0.9, t)) * m[i] / denom;
    }
  }
  double err = 0;
  for (size_t i = 0; i < n; ++i) err = std::max(err, std::fabs(w[i] - wr[i]));
  CHECK(err < 1e-5);
  CHECK(opt.steps() == 3);
}

TEST_CASE("SGD with momentum follows torch.optim.SGD") {
  OptimizerConfig c;
  c.kind = OptimizerKind::sgd;
  c.lr = 0.1;
  c.momentum = 0.9;
  c.weight_decay = 0.01;
  Optimizer<double> opt(c, 3);
  std::vector<double> w = {1, -2, 3}, g = {0.5, 0.5, -1};
  std::vector<double> wr = w, buf(3);
  for (int t = 1; t <= 3; ++t) {
    opt.step(w.data(), g.data(), 1);
    for (int i = 0; i < 3; ++i) {
      const double gi = g[i] + 0.01 * wr[i];
      buf[i] = t == 1 ? gi : 0.9 * buf[i] + gi;
      wr[i] -= 0.1 * buf[i];
    }
  }
  for (int i = 0; i < 3; ++i) CHECK(w[i] == doctest::Approx(wr[i]).epsilon(1e-14));
}

TEST_CASE("optimizer options are validated") {
  OptimizerConfig c;
  c.lr = -1;
  CHECK_THROWS_AS(Optimizer<float>(c, 1), m2d::Error);
  CHECK_THROWS_AS(parse_optimizer("rmsprop"), m2d::Error);
}

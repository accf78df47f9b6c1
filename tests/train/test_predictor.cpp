// The whole predictor: backward against finite differences (double), determinism, learning.
#include <doctest/doctest.h>

#include <vector>

#include "grad_check.h"
#include "train/layers.h"
#include "train/predictor_net.h"

using namespace m2d::train;
using namespace m2d::train::testing;

TEST_CASE("predictor: every parameter gradient and du match finite differences (double)") {
  for (bool shortcut : {true, false}) {
    CAPTURE(shortcut);
    PredictorShape shape;
    shape.embed = 6; shape.hidden = 8; shape.se = 3; shape.blocks = 2; shape.classes = 5; shape.shortcut = shortcut;
    PredictorNet<double> net(shape);
    net.init(7);
    net.set_bn_momentum(0.0);  // the running statistics must not drift between FD evaluations
    // Non-trivial BN affine parameters so their gradients are exercised away from γ = 1, β = 0.
    for (const NamedSlice& s : net.param_slices())
      if (s.name.find(".bn") != std::string::npos) {
        std::vector<double> v = random_vector(s.size, s.offset + 1, 0.3);
        for (size_t i = 0; i < s.size; ++i) net.params()[s.offset + i] += v[i];
      }
    const int n = 7;
    std::vector<double> u = random_vector(n * shape.embed, 99);
    const std::vector<int32_t> labels = {0, 1, 2, 3, 4, 0, 2};
    std::vector<double> logits(n * shape.classes), probs(n * shape.classes), dlogits(n * shape.classes);
    auto loss = [&] {
      net.forward_train(n, u.data(), logits.data());
      return softmax_xent_forward<double>(n, shape.classes, logits.data(), labels.data(), probs.data(), 1);
    };
    loss();
    softmax_xent_backward<double>(n, shape.classes, probs.data(), labels.data(), dlogits.data(), 1);
    std::vector<double> du(u.size());
    net.backward(dlogits.data(), du.data());
    const std::vector<double> analytic = net.grads();
    for (const NamedSlice& s : net.param_slices()) {
      std::vector<double> p(net.params().begin() + s.offset, net.params().begin() + s.offset + s.size);
      std::vector<double> numeric(s.size);
      for (size_t i = 0; i < s.size; ++i) {
        const double keep = net.params()[s.offset + i], h = 1e-6;
        net.params()[s.offset + i] = keep + h;
        const double lp = loss();
        net.params()[s.offset + i] = keep - h;
        const double lm = loss();
        net.params()[s.offset + i] = keep;
        numeric[i] = (lp - lm) / (2 * h);
      }
      std::vector<double> a(analytic.begin() + s.offset, analytic.begin() + s.offset + s.size);
      CAPTURE(s.name);
      // A bias that only feeds a BN (fc1/fc2, and input without the shortcut) has a zero
      // gradient; compare those absolutely.
      double scale = 0;
      for (double v : numeric) scale = std::max(scale, std::fabs(v));
      if (scale < 1e-7) {
        for (size_t i = 0; i < s.size; ++i) CHECK(std::fabs(a[i] - numeric[i]) <= 1e-8);
      } else {
        CHECK(rel_error(a, numeric) <= 1e-4);
      }
    }
    CHECK(rel_error(du, numeric_grad(u, loss)) <= 1e-4);
  }
}

TEST_CASE("predictor: init is seeded; running statistics follow torch's update; eval uses them") {
  PredictorShape shape;
  shape.embed = 16; shape.hidden = 32; shape.se = 4; shape.blocks = 1; shape.classes = 3;
  PredictorNet<float> a(shape), b(shape);
  a.init(5);
  b.init(5);
  CHECK(a.params() == b.params());
  b.init(6);
  CHECK(a.params() != b.params());
  const NamedSlice* w = a.find("predictor.blocks.0.fc1.weight");
  REQUIRE(w);
  for (size_t i = 0; i < w->size; ++i) CHECK(std::fabs(a.params()[w->offset + i]) <= 0.25f);  // 1/√16
  const NamedSlice* rv = a.find("predictor.blocks.0.bn1.running_var");
  REQUIRE(rv);
  CHECK(a.buffers()[rv->offset] == 1.0f);
  std::vector<float> u(8 * 16);
  for (size_t i = 0; i < u.size(); ++i) u[i] = std::sin(0.37f * i);
  std::vector<float> logits(8 * 3), eval(8 * 3);
  a.forward_train(8, u.data(), logits.data());
  CHECK(a.buffers()[rv->offset] != 1.0f);
  a.forward_eval(8, u.data(), eval.data());
  // With running statistics instead of batch statistics the outputs differ.
  CHECK(eval != logits);
}

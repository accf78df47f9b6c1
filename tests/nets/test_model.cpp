// The reference graph end to end on the small configuration with deterministic random tensors:
// shapes, batch and thread independence, options, and errors. Numerical agreement with PyTorch
// is tools/parity.py's job (the parity_* tests in this folder).
#include <doctest/doctest.h>

#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "common/error.h"
#include "nets/model.h"

namespace {

// Every tensor random but fixed by its name; BN variances positive.
std::vector<float> fake_tensor(const std::string& name, const std::vector<int64_t>& shape) {
  int64_t count = 1;
  for (int64_t d : shape) count *= d;
  std::mt19937 rng(uint32_t(std::hash<std::string>{}(name)));
  float lo = -1.f, hi = 1.f;
  const auto ends = [&](const char* tail) {
    const size_t n = std::strlen(tail);
    return name.size() >= n && name.compare(name.size() - n, n, tail) == 0;
  };
  if (ends("running_var")) lo = 0.5f, hi = 2.f;
  else if (ends(".weight") && shape.size() >= 2) {
    const float bound = std::sqrt(3.f / float(count / shape[0]));
    lo = -bound, hi = bound;
  }
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> v(static_cast<size_t>(count));
  for (float& x : v) x = d(rng);
  return v;
}

m2d::ArchConfig small_arch() {
  m2d::ArchConfig a;
  a.base_width = 8;
  a.blocks = {1, 1, 1, 1};
  a.embed_dim = 64;
  a.predictor_hidden = 128;
  a.se_width = 8;
  a.num_classes = 16;
  return a;
}

std::vector<float> random_input(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> d;
  std::vector<float> x(size_t(n) * 128 * 128);
  for (float& v : x) v = d(rng);
  return x;
}

}  // namespace

TEST_SUITE("nets") {
TEST_CASE("model: small configuration, output shapes and invariants") {
  const m2d::Model model(small_arch(), fake_tensor);
  const int n = 2;
  auto x = random_input(n, 1);
  m2d::Outputs out;
  model.run(x.data(), n, out);
  CHECK(out.logits.shape == std::vector<int64_t>{n, 16});
  CHECK(out.u.shape == std::vector<int64_t>{n, 64});
  CHECK(out.ft.shape == std::vector<int64_t>{n, 64, 4});
  CHECK(out.mel.shape == std::vector<int64_t>{n, 1, 128, 128});
  CHECK(out.melody.shape == std::vector<int64_t>{n, 1, 128});
  CHECK(out.rhythm.shape == std::vector<int64_t>{n, 1, 128});
  for (size_t i = 0; i < out.u.data.size(); ++i) {
    const float* ft = out.ft.data.data() + i * 4;
    CHECK(out.u.data[i] == doctest::Approx((ft[0] + ft[1] + ft[2] + ft[3]) / 4).epsilon(1e-6));
  }
  for (float r : out.rhythm.data) CHECK((r >= 0.f && r <= 1.f));
  bool differs = false;  // two different inputs give two different embeddings
  for (int i = 0; i < 64; ++i) differs |= out.u.data[size_t(i)] != out.u.data[size_t(64 + i)];
  CHECK(differs);
}

TEST_CASE("model: a batch equals its phrases run one by one, for every thread count") {
  const m2d::Model model(small_arch(), fake_tensor);
  const int n = 3;
  auto x = random_input(n, 2);
  m2d::Outputs one;
  model.run(x.data(), n, one, m2d::RunOptions{});
  for (int threads : {2, 3, 5}) {
    CAPTURE(threads);
    m2d::RunOptions opt;
    opt.threads = threads;
    m2d::Outputs many;
    model.run(x.data(), n, many, opt);
    CHECK(many.logits.data == one.logits.data);
    CHECK(many.mel.data == one.mel.data);
    CHECK(many.rhythm.data == one.rhythm.data);
  }
  m2d::Workspace ws(model.workspace_bytes(1));
  for (int i = 0; i < n; ++i) {
    m2d::Outputs single;
    model.run(x.data() + size_t(i) * 128 * 128, 1, single, m2d::RunOptions{}, ws);
    CHECK(std::equal(single.logits.data.begin(), single.logits.data.end(), one.logits.data.begin() + i * 16));
    CHECK(std::equal(single.melody.data.begin(), single.melody.data.end(), one.melody.data.begin() + i * 128));
  }
}

TEST_CASE("model: decoders that are absent or not asked for leave their outputs empty") {
  m2d::ArchConfig arch = small_arch();
  arch.has_decoder_mel = false;
  arch.has_decoder_rhythm = false;
  const m2d::Model model(arch, fake_tensor);
  CHECK_FALSE(model.has_mel());
  CHECK(model.has_melody());
  auto x = random_input(1, 3);
  m2d::Outputs out;
  out.mel.data.assign(7, 1.f);  // stale contents must go
  m2d::RunOptions opt;
  opt.melody = false;
  model.run(x.data(), 1, out, opt);
  CHECK(out.mel.shape.empty());
  CHECK(out.mel.data.empty());
  CHECK(out.melody.shape.empty());
  CHECK(out.rhythm.shape.empty());
  CHECK(out.logits.shape == std::vector<int64_t>{1, 16});
}

TEST_CASE("model: bad calls and bad tensors are m2d::Errors that say what is wrong") {
  const m2d::Model model(small_arch(), fake_tensor);
  auto x = random_input(2, 4);
  m2d::Outputs out;
  m2d::Workspace small(model.workspace_bytes(1));
  CHECK_THROWS_WITH_AS(model.run(x.data(), 2, out, m2d::RunOptions{}, small), doctest::Contains("workspace"), m2d::Error);
  CHECK_THROWS_WITH_AS(model.run(x.data(), 0, out), doctest::Contains("batch n = 0"), m2d::Error);
  m2d::RunOptions opt;
  opt.threads = 0;
  CHECK_THROWS_WITH_AS(model.run(x.data(), 1, out, opt), doctest::Contains("threads = 0"), m2d::Error);

  const m2d::TensorReader missing = [](const std::string& name, const std::vector<int64_t>& shape) {
    if (name == "encoder.stages.2.0.conv2.weight")
      throw m2d::Error(m2d::Status::bad_file, "mem: tensor '" + name + "' is missing");
    return fake_tensor(name, shape);
  };
  CHECK_THROWS_WITH_AS(m2d::Model(small_arch(), missing), doctest::Contains("encoder.stages.2.0.conv2.weight"), m2d::Error);
  m2d::ArchConfig bad = small_arch();
  bad.embed_dim = 40;
  CHECK_THROWS_WITH_AS(m2d::Model(bad, fake_tensor), doctest::Contains("embed_dim = 40"), m2d::Error);
}
}

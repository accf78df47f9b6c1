// The footprint options of a Model (issue 8): what is loaded and how the weights are kept never
// changes a result. Models from one file, bit for bit: deploy (E + P, fast copy only) against
// the default (everything, both copies; the deploy load reads every weight of 16 Ki floats or
// more into the one buffer the packed layers give back, TensorSource::recycle); 16-bit panels widened per call (whole or in chunks)
// against weights widened at load; the reference backend's twin built on demand against the
// reference weights kept at load; and the file's pages given back still read the same.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include "common/error.h"
#include "nets/model.h"
#include "nets/weight_file.h"

namespace {

std::string temp_path(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("m2d_test_footprint_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

// The small configuration with every decoder, random tensors (BN variances in [0.5, 1.5]).
std::string write_model(m2d::DType dtype) {
  m2d::ModelConfig c = m2d::small_model_config(6);
  for (int i = 0; i < 6; ++i) {
    c.dance_ids.push_back("d" + std::to_string(i));
    c.dance_names.push_back("D" + std::to_string(i));
    c.dance_beats.push_back(8);
  }
  m2d::WeightWriter w(c);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (const m2d::TensorSpec& t : m2d::expected_tensors(c)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    const bool var = t.name.find("running_var") != std::string::npos;
    const float spread = t.shape.size() >= 2 ? 1.f / std::sqrt(float(n / t.shape[0])) : 1.f;
    std::vector<float> v(static_cast<size_t>(n));
    for (float& x : v) x = var ? 1.f + 0.5f * u(rng) : spread * u(rng);
    w.add(t.name, t.shape, v.data(), dtype);
  }
  const std::string path = temp_path(std::string("model_") + m2d::dtype_name(dtype) + ".m2dw");
  w.write(path);
  return path;
}

std::vector<float> input(int n) {
  std::mt19937 rng(3);
  std::normal_distribution<float> d;
  std::vector<float> x(size_t(n) * 128 * 128);
  for (float& v : x) v = d(rng);
  return x;
}

bool same(const m2d::Tensor& a, const m2d::Tensor& b) {
  return a.shape == b.shape && a.data.size() == b.data.size() &&
         std::memcmp(a.data.data(), b.data.data(), a.data.size() * sizeof(float)) == 0;
}

m2d::Outputs run(const m2d::Model& m, int n, m2d::Backend backend, int threads) {
  m2d::RunOptions o;
  o.backend = backend;
  o.threads = threads;
  m2d::Outputs out;
  const std::vector<float> x = input(n);
  m.run(x.data(), n, out, o);
  return out;
}

void check_same_main(const m2d::Outputs& a, const m2d::Outputs& b) {
  CHECK(same(a.u, b.u));
  CHECK(same(a.ft, b.ft));
  CHECK(same(a.logits, b.logits));
}

void check_same_all(const m2d::Outputs& a, const m2d::Outputs& b) {
  check_same_main(a, b);
  CHECK(same(a.mel, b.mel));
  CHECK(same(a.melody, b.melody));
  CHECK(same(a.rhythm, b.rhythm));
}

}  // namespace

TEST_SUITE("nets") {
TEST_CASE("footprint: deploy models (E + P, one copy) give the default model's results bit for bit") {
  for (m2d::DType dtype : {m2d::DType::f32, m2d::DType::f16, m2d::DType::bf16}) {
    CAPTURE(m2d::dtype_name(dtype));
    auto file = m2d::WeightFile::open(write_model(dtype));
    const m2d::Model full(file);
    const m2d::Model deploy(file, m2d::LoadOptions::deploy());
    CHECK(full.has_mel());
    CHECK(full.has_rhythm());
    CHECK_FALSE(deploy.has_mel());
    CHECK_FALSE(deploy.has_melody());
    CHECK_FALSE(deploy.has_rhythm());
    CHECK((deploy.widen_floats() > 0) == (dtype != m2d::DType::f32));
    for (int threads : {1, 2}) {
      const m2d::Outputs a = run(full, 3, m2d::Backend::fast, threads);
      const m2d::Outputs b = run(deploy, 3, m2d::Backend::fast, threads);
      check_same_main(a, b);
      CHECK(b.mel.data.empty());
      // The reference backend: the deploy model builds its twin on first use.
      const m2d::Outputs ra = run(full, 2, m2d::Backend::reference, threads);
      const m2d::Outputs rb = run(deploy, 2, m2d::Backend::reference, threads);
      check_same_main(ra, rb);
    }
  }
}

TEST_CASE("footprint: 16-bit panels widened per call equal weights widened at load, whole or in chunks") {
  for (m2d::DType dtype : {m2d::DType::f16, m2d::DType::bf16}) {
    CAPTURE(m2d::dtype_name(dtype));
    auto file = m2d::WeightFile::open(write_model(dtype));
    m2d::LoadOptions wide;
    wide.storage.half = false;  // widened and folded at load, packed in fp32 (the old way)
    m2d::LoadOptions chunks;
    chunks.widen_budget = 1;  // every convolution one 8-channel panel at a time
    const m2d::Model a(file, wide), b(file), c(file, chunks);
    CHECK(a.widen_floats() == 0);
    CHECK(c.widen_floats() < b.widen_floats());
    for (int threads : {1, 2})
      for (m2d::Isa isa : {m2d::Isa::scalar, m2d::best_isa()}) {
        CAPTURE(threads);
        CAPTURE(m2d::isa_name(isa));
        m2d::RunOptions o;
        o.threads = threads;
        o.max_isa = isa;
        const std::vector<float> x = input(2);
        m2d::Outputs oa, ob, oc;
        a.run(x.data(), 2, oa, o);
        b.run(x.data(), 2, ob, o);
        c.run(x.data(), 2, oc, o);
        check_same_all(oa, ob);
        check_same_all(oa, oc);
      }
  }
}

TEST_CASE("footprint: options that keep no weights, or no fast copy, are refused with a message") {
  auto file = m2d::WeightFile::open(write_model(m2d::DType::f32));
  m2d::LoadOptions none;
  none.storage.reference = none.storage.fast = false;
  CHECK_THROWS_WITH_AS(m2d::Model(file, none), doctest::Contains("neither"), m2d::Error);
  m2d::LoadOptions ref_only;
  ref_only.storage.fast = false;
  const m2d::Model m(file, ref_only);
  const std::vector<float> x = input(1);
  m2d::Outputs out;
  CHECK_THROWS_WITH_AS(m.run(x.data(), 1, out, m2d::RunOptions{}), doctest::Contains("storage.fast"), m2d::Error);
  m2d::RunOptions r;
  r.backend = m2d::Backend::reference;
  m.run(x.data(), 1, out, r);
  CHECK(out.logits.data.size() == 6);
}

TEST_CASE("footprint: a file whose pages were given back reads the same") {
  for (m2d::WeightFile::LoadMode mode : {m2d::WeightFile::LoadMode::map, m2d::WeightFile::LoadMode::copy}) {
    auto file = m2d::WeightFile::open(write_model(m2d::DType::f16), mode);
    const std::string name = "encoder.stages.1.0.conv2.weight";
    const std::vector<float> before = file->read_f32(name);
    file->release(name);
    file->release_all();
    CHECK(file->read_f32(name) == before);
    CHECK(file->half_view(name)[0] == m2d::f32_to_f16(before[0]));
    CHECK_THROWS_WITH_AS(m2d::WeightFile::open(write_model(m2d::DType::f32))->half_view(name),
                         doctest::Contains("half_view needs f16 or bf16"), m2d::Error);
  }
}
}

// The fast backend's promise that a phrase's result does not depend on the batch it runs in or
// on the thread count, bit for bit, on the small configuration (random weights), every engine
// the CPU runs: covers the narrow transposed convolution (D1's c_out < 8 layers), D1's
// image-by-image phases (n > 1 only), the SIMD pool / means / gate, P's one-thread SE, and
// Model::run's chunks of 8 phrases.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "kernels/cpu_features.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "tests/kernels/kernel_test_util.h"

using namespace m2d;
using namespace m2d_test;

namespace {

std::vector<float> tensor_values(const TensorSpec& spec, uint32_t seed) {
  int64_t count = 1, fan_in = 1;
  for (int64_t d : spec.shape) count *= d;
  for (size_t i = 1; i < spec.shape.size(); ++i) fan_in *= spec.shape[i];
  const std::string tail = ".running_var";
  const bool var = spec.name.size() > tail.size() && spec.name.compare(spec.name.size() - tail.size(), tail.size(), tail) == 0;
  const float a = spec.shape.size() >= 2 ? 1.7f / std::sqrt(float(fan_in)) : 0.5f;
  return var ? random_floats(size_t(count), seed, 0.5f, 1.5f) : random_floats(size_t(count), seed, -a, a);
}

// Image i of a batched output equals the batch-1 output, bit for bit.
void check_image(const Tensor& batch, const Tensor& alone, int i, const char* what) {
  CAPTURE(what);
  CAPTURE(i);
  REQUIRE(!alone.data.empty());
  const size_t per = alone.data.size();
  REQUIRE(batch.data.size() >= (size_t(i) + 1) * per);
  CHECK(std::memcmp(batch.data.data() + size_t(i) * per, alone.data.data(), per * sizeof(float)) == 0);
}

}  // namespace

TEST_SUITE("kernels") {
namespace {
Model random_small_model(const ModelConfig& cfg) {
  std::vector<std::pair<std::string, std::vector<float>>> tensors;
  uint32_t seed = 40;
  for (const TensorSpec& spec : expected_tensors(cfg)) tensors.emplace_back(spec.name, tensor_values(spec, ++seed));
  const TensorReader read = [tensors](const std::string& name, const std::vector<int64_t>&) {
    for (const auto& t : tensors)
      if (t.first == name) return t.second;
    return std::vector<float>{};
  };
  return Model(cfg.arch, read);
}
}  // namespace

TEST_CASE("fast backend: a batch past one chunk (Model::run's chunks of 8) equals its phrases one by one") {
  const ModelConfig cfg = small_model_config(16);
  const Model model = random_small_model(cfg);
  const int n = 11;  // a chunk of 8, then 3
  const size_t per = size_t(cfg.arch.input_frames) * cfg.arch.input_bands;
  const auto x = random_floats(per * n, 321u);
  RunOptions opt;
  opt.threads = 2;
  Outputs batch;
  model.run(x.data(), n, batch, opt);
  for (int i = 0; i < n; ++i) {
    Outputs alone;
    model.run(x.data() + per * i, 1, alone, opt);
    check_image(batch.logits, alone.logits, i, "logits");
    check_image(batch.mel, alone.mel, i, "mel");
    check_image(batch.u, alone.u, i, "u");
  }
}

TEST_CASE("fast backend: a phrase's result does not depend on the batch or the threads (bit for bit)") {
  const ModelConfig cfg = small_model_config(16);
  const Model model = random_small_model(cfg);
  const int n = 3;
  const size_t per = size_t(cfg.arch.input_frames) * cfg.arch.input_bands;
  const auto x = random_floats(per * n, 123u);
  for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
    if (!cpu_supports(isa)) continue;
    CAPTURE(std::string(isa_name(isa)));
    RunOptions opt;
    opt.backend = Backend::fast;
    opt.max_isa = isa;
    opt.threads = 2;
    Outputs batch;
    model.run(x.data(), n, batch, opt);
    for (int i = 0; i < n; ++i)
      for (int threads : {1, 2}) {
        CAPTURE(threads);
        RunOptions one = opt;
        one.threads = threads;
        Outputs alone;
        model.run(x.data() + per * i, 1, alone, one);
        check_image(batch.logits, alone.logits, i, "logits");
        check_image(batch.mel, alone.mel, i, "mel");
        check_image(batch.melody, alone.melody, i, "melody");
        check_image(batch.rhythm, alone.rhythm, i, "rhythm");
        check_image(batch.u, alone.u, i, "u");
      }
  }
}
}

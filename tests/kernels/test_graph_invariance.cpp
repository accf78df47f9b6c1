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
#include "tests/kernels/random_model.h"

using namespace m2d;
using namespace m2d_test;

namespace {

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
  const auto tensors = random_model_tensors(cfg, 40);
  const TensorReader read = [tensors](const std::string& name, const std::vector<int64_t>&) { return tensors.at(name); };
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

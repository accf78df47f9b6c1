// The fast backend of the whole graph (E, D1, D2, D3, P) against the reference backend, on the
// small configuration with random weights: every engine the CPU runs, batch 1 and 3, 1 and 2
// threads. Kernel-level agreement is checked in the other files; this checks the plumbing
// (packing at load, the phase and linear special cases, scratch, the per-layer thread split).
#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "kernels/cpu_features.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "tests/kernels/kernel_test_util.h"

using namespace m2d;
using namespace m2d_test;

namespace {

// Through ~60 layers the two summation orders drift further apart than one kernel's 1e-5.
constexpr double kGraphRelTolerance = 1e-4;

std::map<std::string, std::vector<float>> random_tensors(const ModelConfig& cfg) {
  std::map<std::string, std::vector<float>> t;
  uint32_t seed = 7;
  for (const TensorSpec& spec : expected_tensors(cfg)) {
    int64_t count = 1;
    for (int64_t d : spec.shape) count *= d;
    const std::string tail = ".running_var";
    const bool var = spec.name.size() > tail.size() && spec.name.compare(spec.name.size() - tail.size(), tail.size(), tail) == 0;
    const bool weight = spec.shape.size() >= 2;
    // Weights scaled by fan-in keep activations O(1) through the trunk.
    int64_t fan_in = 1;
    for (size_t i = 1; i < spec.shape.size(); ++i) fan_in *= spec.shape[i];
    const float a = weight ? 1.7f / std::sqrt(float(fan_in)) : 0.5f;
    t[spec.name] = var ? random_floats(size_t(count), ++seed, 0.5f, 1.5f) : random_floats(size_t(count), ++seed, -a, a);
  }
  return t;
}

void check_tensor(const Tensor& got, const Tensor& want, const char* what) {
  CAPTURE(what);
  REQUIRE(got.shape == want.shape);
  CHECK(max_rel_error(got.data.data(), want.data.data(), want.data.size()) <= kGraphRelTolerance);
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("fast backend: the whole graph matches the reference backend") {
  const ModelConfig cfg = small_model_config(16);
  const auto tensors = random_tensors(cfg);
  const TensorReader read = [&](const std::string& name, const std::vector<int64_t>&) { return tensors.at(name); };
  const Model model(cfg.arch, read);
  for (int n : {1, 3}) {
    const auto x = random_floats(size_t(n) * cfg.arch.input_frames * cfg.arch.input_bands, 99u + uint32_t(n));
    Outputs want;
    model.run(x.data(), n, want, RunOptions{});
    for (Isa isa : {Isa::avx512, Isa::avx2, Isa::scalar}) {
      if (!cpu_supports(isa)) {
        MESSAGE("skipped " << isa_name(isa));
        continue;
      }
      for (int threads : {1, 2}) {
        RunOptions opt;
        opt.backend = Backend::fast;
        opt.max_isa = isa;
        opt.threads = threads;
        Outputs got;
        model.run(x.data(), n, got, opt);
        CAPTURE(isa_name(isa));
        CAPTURE(n);
        CAPTURE(threads);
        check_tensor(got.u, want.u, "u");
        check_tensor(got.ft, want.ft, "ft");
        check_tensor(got.logits, want.logits, "logits");
        check_tensor(got.mel, want.mel, "mel");
        check_tensor(got.melody, want.melody, "melody");
        check_tensor(got.rhythm, want.rhythm, "rhythm");
      }
    }
  }
}
}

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
#include "tests/kernels/random_model.h"

using namespace m2d;
using namespace m2d_test;

namespace {

// Through ~60 layers the two summation orders drift further apart than one kernel's 1e-5.
constexpr double kGraphRelTolerance = 1e-4;

void check_tensor(const Tensor& got, const Tensor& want, const char* what) {
  CAPTURE(what);
  REQUIRE(got.shape == want.shape);
  CHECK(max_rel_error(got.data.data(), want.data.data(), want.data.size()) <= kGraphRelTolerance);
}

}  // namespace

TEST_SUITE("kernels") {
TEST_CASE("fast backend: the whole graph matches the reference backend") {
  const ModelConfig cfg = small_model_config(16);
  const auto tensors = random_model_tensors(cfg, 7);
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

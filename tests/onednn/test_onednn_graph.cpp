// The whole small-configuration graph through the oneDNN backend against the reference backend
// (rel. error <= 1e-4 after ~60 layers), batch 1 and 3, 1 and 2 threads; a second run of the same
// Model reuses the cached primitives and gives the same bits; two threads running one Model at
// once (each its own session) both get the right answer. An int8 model (m2d-convert quantize's
// library call) through oneDNN's int8 convolutions agrees with m2d's own int8 engine.
#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "backends/onednn/onednn.h"
#include "nets/model.h"
#include "nets/quantize.h"
#include "nets/weight_file.h"
#include "tests/kernels/kernel_test_util.h"
#include "tests/kernels/random_model.h"
#include "tests/weights/weights_fixture.h"

using namespace m2d;
using namespace m2d_test;

namespace {

constexpr double kGraphRelTolerance = 1e-4;

void check_all(const Outputs& got, const Outputs& want) {
  const std::pair<const char*, const Tensor Outputs::*> all[] = {{"u", &Outputs::u},         {"ft", &Outputs::ft},
                                                                {"logits", &Outputs::logits}, {"mel", &Outputs::mel},
                                                                {"melody", &Outputs::melody}, {"rhythm", &Outputs::rhythm}};
  for (const auto& entry : all) {
    const char* what = entry.first;  // a plain variable: clang 14 can't CAPTURE a structured binding
    CAPTURE(what);
    const Tensor& g = got.*entry.second;
    const Tensor& w = want.*entry.second;
    REQUIRE(g.shape == w.shape);
    REQUIRE(!w.data.empty());
    CHECK(max_rel_error(g.data.data(), w.data.data(), w.data.size()) <= kGraphRelTolerance);
  }
}

}  // namespace

TEST_SUITE("onednn") {
TEST_CASE("onednn backend: the whole small graph matches the reference backend") {
  const ModelConfig cfg = small_model_config(16);
  REQUIRE(cfg.arch.has_decoder_mel);
  const auto tensors = random_model_tensors(cfg, 11);
  const TensorReader read = [&](const std::string& name, const std::vector<int64_t>&) { return tensors.at(name); };
  const Model model(cfg.arch, read);
  for (int n : {1, 3}) {
    const auto x = random_floats(size_t(n) * cfg.arch.input_frames * cfg.arch.input_bands, 300u + uint32_t(n));
    RunOptions ref;
    ref.backend = Backend::reference;
    Outputs want;
    model.run(x.data(), n, want, ref);
    for (int threads : {1, 2}) {
      RunOptions opt;
      opt.backend = Backend::onednn;
      opt.threads = threads;
      Outputs got, again;
      Workspace ws(model.workspace_bytes(n));
      model.run(x.data(), n, got, opt, ws);
      model.run(x.data(), n, again, opt, ws);  // cached primitives, scratchpad now in ws
      CAPTURE(n);
      CAPTURE(threads);
      check_all(got, want);
      CHECK(again.u.data == got.u.data);
      CHECK(again.mel.data == got.mel.data);
    }
  }
  MESSAGE(model.onednn_engine()->implementations().size() << " primitives cached");
}

TEST_CASE("onednn backend: two sessions on two threads share one Model") {
  const ModelConfig cfg = small_model_config(16);
  const auto tensors = random_model_tensors(cfg, 11);
  const TensorReader read = [&](const std::string& name, const std::vector<int64_t>&) { return tensors.at(name); };
  const Model model(cfg.arch, read);
  const int n = 2;
  const auto x = random_floats(size_t(n) * cfg.arch.input_frames * cfg.arch.input_bands, 77u);
  RunOptions ref;
  ref.backend = Backend::reference;
  Outputs want;
  model.run(x.data(), n, want, ref);
  Outputs got[2];
  std::thread threads[2];
  for (int t = 0; t < 2; ++t)
    threads[t] = std::thread([&, t] {
      RunOptions opt;
      opt.backend = Backend::onednn;
      opt.threads = 1;
      Workspace ws(model.workspace_bytes(n));
      for (int rep = 0; rep < 3; ++rep) model.run(x.data(), n, got[t], opt, ws);
    });
  for (std::thread& th : threads) th.join();
  for (const Outputs& g : got) check_all(g, want);
}

TEST_CASE("onednn backend, int8 model: oneDNN's int8 convolutions agree with m2d's int8 engine") {
  if (!precision_runs(Precision::int8)) {
    MESSAGE("skipped: " << precision_fallback_message(Precision::int8));
    return;
  }
  const std::string dir = temp_dir("onednn_int8");
  const std::string src = write_small_random_model(dir + "/fp32.m2dw"), dst = dir + "/int8.m2dw";
  auto fp32_file = WeightFile::open(src);
  const ArchConfig& arch = fp32_file->config().arch;
  const int64_t in = int64_t(arch.input_frames) * arch.input_bands;
  const auto phrases = random_floats(size_t(6 * in), 77u, -1.f, 1.f);
  quantize_weight_file(src, dst, phrases.data(), 6, QuantizeOptions{});
  LoadOptions int8_load;
  int8_load.storage.precision = Precision::int8;
  const Model fp32(fp32_file), int8(WeightFile::open(dst), int8_load);
  const int n = 3, e = fp32.embed_dim();
  const auto x = random_floats(size_t(n * in), 123u, -1.f, 1.f);
  RunOptions opt;
  opt.mel = opt.melody = opt.rhythm = false;
  Outputs want, m2d_int8;
  fp32.run(x.data(), n, want, opt);
  int8.run(x.data(), n, m2d_int8, opt);
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    RunOptions o = opt;
    o.backend = Backend::onednn;
    o.threads = threads;
    Outputs got;
    Workspace ws(int8.workspace_bytes(n));
    int8.run(x.data(), n, got, o, ws);
    double vs_m2d = 1, vs_fp32 = 1;
    for (int i = 0; i < n; ++i) {
      vs_m2d = std::min(vs_m2d, cosine(got.u.data.data() + i * e, m2d_int8.u.data.data() + i * e, size_t(e)));
      vs_fp32 = std::min(vs_fp32, cosine(got.u.data.data() + i * e, want.u.data.data() + i * e, size_t(e)));
    }
    MESSAGE("oneDNN int8: min cosine of u against m2d int8 " << vs_m2d << ", against fp32 " << vs_fp32);
    CHECK(vs_m2d >= 0.999);
    CHECK(vs_fp32 >= 0.995);
  }
  int int8_primitives = 0;
  for (const std::string& impl : int8.onednn_engine()->implementations()) int8_primitives += impl.find(" int8:") != std::string::npos;
  CHECK(int8_primitives > 0);
  MESSAGE(int8_primitives << " oneDNN int8 primitives");
}
}

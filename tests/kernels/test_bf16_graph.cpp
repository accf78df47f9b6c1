// The whole graph loaded for bf16 (LoadOptions::storage.precision, docs/precision.md) against
// the same model in fp32, on the small configuration with random weights: the embedding u and
// the logits stay within bf16's error, a phrase's result does not depend on the batch or the
// thread count (bit for bit), the layers chosen for bf16 are those of docs/precision.md, and a
// CPU without AVX-512 BF16 runs fp32 instead.
#include <doctest/doctest.h>

#include <cmath>
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "nets/model.h"
#include "tests/kernels/kernel_test_util.h"
#include "tests/kernels/random_model.h"

using namespace m2d;
using namespace m2d_test;

TEST_SUITE("kernels") {
TEST_CASE("bf16 graph: close to fp32, independent of batch and threads; which layers run bf16") {
  const ModelConfig cfg = small_model_config(16);
  const auto tensors = random_model_tensors(cfg, 11);
  const TensorReader read = [&](const std::string& name, const std::vector<int64_t>&) { return tensors.at(name); };
  LoadOptions bf16_load;
  bf16_load.storage.precision = Precision::bf16;
  const Model fp32(cfg.arch, read), bf16(cfg.arch, read, bf16_load);
  CHECK(bf16.precision() == (precision_runs(Precision::bf16) ? Precision::bf16 : Precision::fp32));
  if (!precision_runs(Precision::bf16)) MESSAGE("this CPU runs the bf16 model in fp32: " << precision_fallback_message(Precision::bf16));
  // Which layers run bf16 (docs/precision.md): all of E's after the stem but the first block's 1x1 ones.
  const std::vector<std::string> names = bf16.encoder().bf16_layer_names();
  const auto has = [&](const std::string& n) { return std::find(names.begin(), names.end(), n) != names.end(); };
  if (precision_runs(Precision::bf16)) {
    CHECK_FALSE(has("encoder.stages.0.0.conv1"));
    CHECK_FALSE(has("encoder.stages.0.0.conv3"));
    CHECK_FALSE(has("encoder.stages.0.0.downsample.0"));
    CHECK(has("encoder.stages.0.0.conv2"));
    CHECK(has("encoder.stages.1.0.conv1"));
    CHECK(has("encoder.stages.1.0.downsample.0"));
    CHECK(has("encoder.conv6"));
    int convs = 2;  // the stem and conv_6
    for (int blocks : cfg.arch.blocks) convs += 3 * blocks + 1;
    const int stem = has("encoder.conv1") ? 0 : 1;  // fp32 where its single-channel engine runs
    CHECK(int(names.size()) == convs - 3 - stem);
  } else {
    CHECK(names.empty());
  }
  const int64_t in = int64_t(cfg.arch.input_frames) * cfg.arch.input_bands;
  const auto x = random_floats(size_t(3 * in), 123u);
  const int e = fp32.embed_dim(), k = fp32.num_classes();
  RunOptions opt;
  opt.mel = opt.melody = opt.rhythm = false;
  Outputs want, got3, got1;
  fp32.run(x.data(), 3, want, opt);
  bf16.run(x.data(), 3, got3, opt);
  double worst_u = 1, worst_logits = 0;
  for (int i = 0; i < 3; ++i) {
    worst_u = std::min(worst_u, cosine(got3.u.data.data() + i * e, want.u.data.data() + i * e, size_t(e)));
    worst_logits = std::max(worst_logits, max_rel_error(got3.logits.data.data() + i * k, want.logits.data.data() + i * k, size_t(k)));
  }
  MESSAGE("bf16 vs fp32: min cosine of u " << worst_u << ", max relative error of the logits " << worst_logits);
  CHECK(worst_u >= 0.9999);
  CHECK(worst_logits <= 0.02);
  // Phrase 1 alone, and on 2 threads: the same bits as inside the batch of 3 on 1 thread.
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    RunOptions o = opt;
    o.threads = threads;
    bf16.run(x.data() + in, 1, got1, o);
    CHECK(std::memcmp(got1.u.data.data(), got3.u.data.data() + e, sizeof(float) * size_t(e)) == 0);
    CHECK(std::memcmp(got1.logits.data.data(), got3.logits.data.data() + k, sizeof(float) * size_t(k)) == 0);
  }
}
}

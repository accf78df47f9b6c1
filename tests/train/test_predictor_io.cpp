// A trained predictor written into a weight file: E and the decoders are copied bit for bit,
// the file loads in the inference graph (nets/model.h, what m2d-infer runs), and the graph's
// logits match the training code's own eval-mode forward pass on the graph's own u.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "nets/model.h"
#include "nets/weight_file.h"
#include "train/predictor_io.h"
#include "train/rng.h"
#include "train/trainer.h"

using namespace m2d;
using namespace m2d::train;
namespace fs = std::filesystem;

namespace {

// Every tensor of `config`, random; BN variances positive, as a trained model's are.
void write_random_model(const ModelConfig& config, const std::string& path) {
  WeightWriter w(config);
  Rng rng(3);
  for (const TensorSpec& t : expected_tensors(config)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    const bool var = t.name.find("running_var") != std::string::npos;
    const bool bn_w = t.name.find("bn") != std::string::npos && t.name.size() > 7 &&
                      t.name.compare(t.name.size() - 7, 7, ".weight") == 0;
    const double fan = t.shape.size() >= 2 ? static_cast<double>(n / t.shape[0]) : 1.0;
    for (float& x : v)
      x = static_cast<float>(var ? rng.uniform(0.5, 1.5) : bn_w ? rng.uniform(0.5, 1.5) : rng.normal() / std::sqrt(fan));
    w.add(t.name, t.shape, v.data());
  }
  w.write(path);
}

}  // namespace

TEST_CASE("coascent output file: E copied, P replaced, loads in the inference graph with matching logits") {
  const fs::path dir = fs::path("train_io");
  fs::create_directories(dir);
  const std::string in_path = (dir / "in.m2dw").string(), out_path = (dir / "out.m2dw").string();
  ModelConfig config = small_model_config(16);
  write_random_model(config, in_path);
  auto in = WeightFile::open(in_path);

  PredictorNet<float> net(PredictorShape::from(config.arch));
  load_predictor(*in, net);
  const NamedSlice* w0 = net.find("predictor.input.weight");
  REQUIRE(w0);
  CHECK(net.params()[w0->offset] == in->read_f32("predictor.input.weight")[0]);
  // A few training steps so P (and the BN running statistics) differ from the input's.
  TrainConfig tc;
  tc.epochs = 3;
  tc.batch = 16;
  Trainer trainer(net, tc);
  const int e = config.arch.embed_dim, n = 64;
  std::vector<float> u(n * e);
  std::vector<int32_t> y(n);
  Rng rng(9);
  for (float& x : u) x = static_cast<float>(rng.normal());
  for (int32_t& l : y) l = static_cast<int32_t>(rng.below(16));
  trainer.fit(u.data(), y.data(), n);
  std::vector<float> m(16 * 16, 1.0f / 16);
  write_with_predictor(*in, net, m, out_path);

  auto out = WeightFile::open(out_path);
  for (const TensorInfo& t : in->tensors()) {
    if (t.name.rfind("predictor.", 0) == 0) continue;
    CAPTURE(t.name);
    CHECK(out->read_f32(t.name) == in->read_f32(t.name));
  }
  for (const NamedSlice& s : net.param_slices()) {
    CAPTURE(s.name);
    const std::vector<float> v = out->read_f32(s.name);
    CHECK(std::equal(v.begin(), v.end(), net.params().begin() + s.offset));
  }
  REQUIRE(out->has_transition());
  CHECK(out->read_f32("transition") == m);

  Model model(out);
  const int batch = 3;
  std::vector<float> x(static_cast<size_t>(batch) * config.arch.input_frames * config.arch.input_bands);
  for (float& v : x) v = static_cast<float>(rng.uniform(-1, 1));
  Outputs o;
  RunOptions ro;
  ro.mel = ro.melody = ro.rhythm = false;
  model.run(x.data(), batch, o, ro);
  REQUIRE(o.u.data.size() == static_cast<size_t>(batch) * e);
  std::vector<float> logits(batch * 16);
  PredictorNet<float> reloaded(PredictorShape::from(out->config().arch));
  load_predictor(*out, reloaded);
  reloaded.forward_eval(batch, o.u.data.data(), logits.data());
  double diff = 0, scale = 0;
  for (size_t i = 0; i < logits.size(); ++i) {
    diff = std::max(diff, std::fabs(static_cast<double>(logits[i]) - o.logits.data[i]));
    scale = std::max(scale, std::fabs(static_cast<double>(o.logits.data[i])));
  }
  MESSAGE("inference graph vs training forward: max diff " << diff << ", max |logit| " << scale);
  CHECK(diff <= 1e-4 * scale);
}

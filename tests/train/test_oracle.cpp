// One whole predictor training step against PyTorch autograd (tools/train_oracle.py): logits,
// loss, every parameter gradient, the BN running statistics and the parameters after one Adam
// (or SGD) step, in fp32. Skipped (not failed) when /usr/bin/python3 has no torch.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/npy.h"
#include "train/layers.h"
#include "train/optimizer.h"
#include "train/predictor_net.h"

using namespace m2d::train;
namespace fs = std::filesystem;

namespace {

constexpr double kTorchTol = 1e-4;  // max|c++ - torch| / max|torch| per tensor (issue 6)

double rel(const float* a, const std::vector<float>& b) {
  double diff = 0, scale = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    diff = std::max(diff, std::fabs(static_cast<double>(a[i]) - b[i]));
    scale = std::max(scale, std::fabs(static_cast<double>(b[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

bool run_oracle(const fs::path& dir, const std::string& extra) {
  fs::remove_all(dir);
  const std::string cmd = std::string(M2D_PYTHON) + " -c 'import torch' 2>/dev/null && " + M2D_PYTHON + " " +
                          M2D_SOURCE_DIR + "/tools/train_oracle.py " + dir.string() + " " + extra;
  return std::system(cmd.c_str()) == 0 && fs::exists(dir / "config.json");
}

void check_step(const fs::path& dir) {
  std::ifstream cf(dir / "config.json");
  const nlohmann::json cfg = nlohmann::json::parse(cf);
  PredictorShape shape;
  shape.embed = cfg["embed"];
  shape.hidden = cfg["hidden"];
  shape.se = cfg["se"];
  shape.blocks = cfg["blocks"];
  shape.classes = cfg["classes"];
  shape.shortcut = cfg["shortcut"];
  const int n = cfg["batch"];
  PredictorNet<float> net(shape);
  auto load = [&](const std::string& sub, const NamedSlice& s) {
    const std::vector<float> v = m2d::npy_read((dir / sub / (s.name + ".npy")).string()).to_float();
    REQUIRE(v.size() == s.size);
    return v;
  };
  for (const NamedSlice& s : net.param_slices()) {
    const std::vector<float> v = load("before", s);
    std::copy(v.begin(), v.end(), net.params().begin() + s.offset);
  }
  for (const NamedSlice& s : net.buffer_slices()) {
    const std::vector<float> v = load("before", s);
    std::copy(v.begin(), v.end(), net.buffers().begin() + s.offset);
  }
  const std::vector<float> u = m2d::npy_read((dir / "u.npy").string()).to_float();
  const std::vector<float> labels_f = m2d::npy_read((dir / "labels.npy").string()).to_float();
  std::vector<int32_t> labels(labels_f.begin(), labels_f.end());
  net.set_threads(2);
  std::vector<float> logits(n * shape.classes), probs(logits.size()), dlogits(logits.size());
  net.forward_train(n, u.data(), logits.data());
  const float loss = softmax_xent_forward<float>(n, shape.classes, logits.data(), labels.data(), probs.data(), 1);
  softmax_xent_backward<float>(n, shape.classes, probs.data(), labels.data(), dlogits.data(), 1);
  net.backward(dlogits.data());
  const std::vector<float> ref_logits = m2d::npy_read((dir / "logits.npy").string()).to_float();
  const float ref_loss = m2d::npy_read((dir / "loss.npy").string()).to_float()[0];
  CHECK(rel(logits.data(), ref_logits) <= kTorchTol);
  CHECK(std::fabs(loss - ref_loss) <= kTorchTol * std::fabs(ref_loss));
  double worst = 0;
  for (const NamedSlice& s : net.param_slices()) {
    const std::vector<float> ref = load("grad", s);
    CAPTURE(s.name);
    const float* got = net.grads().data() + s.offset;
    double scale = 0;
    for (float x : ref) scale = std::max(scale, std::fabs(static_cast<double>(x)));
    CAPTURE(got[0]);
    CAPTURE(ref[0]);
    if (scale < 1e-6) {
      // fc biases in front of a BN: zero up to rounding on both sides.
      for (size_t i = 0; i < s.size; ++i) CHECK(std::fabs(got[i]) <= 1e-5);
    } else {
      const double r = rel(got, ref);
      worst = std::max(worst, r);
      CHECK(r <= kTorchTol);
    }
  }
  MESSAGE("worst gradient error vs torch: " << worst << ", logits " << rel(logits.data(), ref_logits));
  for (const NamedSlice& s : net.buffer_slices()) {
    CAPTURE(s.name);
    CHECK(rel(net.buffers().data() + s.offset, load("after", s)) <= kTorchTol);
  }
  OptimizerConfig oc;
  oc.kind = parse_optimizer(cfg["optimizer"].get<std::string>());
  oc.momentum = cfg["momentum"];
  oc.lr = cfg["lr"];
  oc.weight_decay = cfg["weight_decay"];
  Optimizer<float> opt(oc, net.params().size());
  opt.step(net.params().data(), net.grads().data(), 2);
  for (const NamedSlice& s : net.param_slices()) {
    CAPTURE(s.name);
    CHECK(rel(net.params().data() + s.offset, load("after", s)) <= kTorchTol);
  }
}

}  // namespace

TEST_CASE("predictor step: logits, loss, gradients, running stats and the Adam/SGD step match PyTorch (fp32)") {
  for (const std::string extra : {"--seed 1", "--seed 2 --no-shortcut --batch 9 --classes 23 --optimizer sgd"}) {
    CAPTURE(extra);
    const fs::path dir = fs::path("train_oracle") / std::to_string(std::hash<std::string>{}(extra));
    if (!run_oracle(dir, extra)) {
      MESSAGE("skipped: " << M2D_PYTHON << " cannot run tools/train_oracle.py (no torch?)");
      return;
    }
    check_step(dir);
  }
}

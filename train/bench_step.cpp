#include "train/bench_step.h"

#include <algorithm>
#include <chrono>

#include "train/rng.h"
#include "train/trainer.h"

namespace m2d {
namespace train {

StepTiming bench_step(const PredictorShape& shape, int batch, int iters, int warmup, int threads,
                      const OptimizerConfig& optimizer) {
  PredictorNet<float> net(shape);
  net.init(1);
  TrainConfig config;
  config.batch = batch;
  config.threads = threads;
  config.optimizer = optimizer;
  Trainer trainer(net, config);
  Rng rng(2);
  std::vector<float> u(static_cast<size_t>(batch) * shape.embed);
  for (float& x : u) x = static_cast<float>(rng.normal());
  std::vector<int32_t> labels(batch);
  for (int32_t& l : labels) l = static_cast<int32_t>(rng.below(shape.classes));
  StepTiming t;
  for (int i = 0; i < warmup; ++i) trainer.step(u.data(), labels.data(), batch);
  std::vector<double> ms;
  for (int i = 0; i < iters; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const float loss = trainer.step(u.data(), labels.data(), batch);
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    if (i == 0) t.first_loss = loss;
    t.last_loss = loss;
  }
  t.iters = iters;
  if (!ms.empty()) {
    std::vector<double> sorted = ms;
    std::sort(sorted.begin(), sorted.end());
    t.median_ms = sorted[sorted.size() / 2];
    t.min_ms = sorted.front();
  }
  return t;
}

}  // namespace train
}  // namespace m2d

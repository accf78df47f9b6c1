// Times one training step (forward, backward, optimizer) of the predictor on random data, the
// C++ side of bench/train_step.py. Weights, data and labels are seeded; the step is the one
// Trainer::step runs.
#pragma once

#include <vector>

#include "train/optimizer.h"
#include "train/predictor_net.h"

namespace m2d {
namespace train {

struct StepTiming {
  double median_ms = 0, min_ms = 0;
  int iters = 0;
  double first_loss = 0, last_loss = 0;
};

StepTiming bench_step(const PredictorShape& shape, int batch, int iters, int warmup, int threads,
                      const OptimizerConfig& optimizer);

}  // namespace train
}  // namespace m2d

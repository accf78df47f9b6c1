// Supervised training of the predictor on embeddings: mini-batches of a seeded shuffle,
// softmax cross-entropy, Adam or SGD. Same seed, data and thread count: the same weights, bit
// for bit (in fact the thread count does not change them either: no reduction is split).
#pragma once

#include <cstdint>
#include <vector>

#include "train/optimizer.h"
#include "train/predictor_net.h"

namespace m2d {
namespace train {

struct TrainConfig {
  int epochs = 10;           // passes over the data per fit(), >= 0
  int batch = 64;            // samples per step, >= 2 (BatchNorm); a last partial batch of 1 is dropped
  OptimizerConfig optimizer;
  uint64_t seed = 1;         // shuffling
  int threads = 2;           // OpenMP team size
  void validate() const;     // Error(bad_argument) naming the field
};

class Trainer {
 public:
  // `net` must outlive the trainer. The optimizer state starts empty.
  Trainer(PredictorNet<float>& net, const TrainConfig& config);

  // One step on a batch: u [n, E], labels [n] in [0, K). Returns the batch's mean loss.
  float step(const float* u, const int32_t* labels, int n);
  // config.epochs passes over `count` samples (u [count, E]); returns the last epoch's mean loss.
  double fit(const float* u, const int32_t* labels, int64_t count);
  // Forgets the optimizer's moments (a new fine-tuning round starts from the weights only).
  void reset_optimizer() { optimizer_.reset(); }

 private:
  PredictorNet<float>& net_;
  TrainConfig config_;
  Optimizer<float> optimizer_;
  uint64_t shuffle_state_;
  std::vector<float> logits_, probs_, dlogits_, batch_u_;
  std::vector<int32_t> batch_labels_;
};

// Softmax probabilities of the predictor in eval mode, [count, K], computed in chunks of `chunk`.
std::vector<float> predict_probs(PredictorNet<float>& net, const float* u, int64_t count, int chunk = 256);

// Accuracy of argmax(probs) against labels (labels < 0 are skipped); NaN when nothing counts.
double accuracy(const std::vector<float>& probs, int k, const std::vector<int32_t>& labels);

}  // namespace train
}  // namespace m2d

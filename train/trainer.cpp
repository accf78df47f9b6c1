#include "train/trainer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "common/error.h"
#include "train/layers.h"
#include "train/rng.h"

namespace m2d {
namespace train {

void TrainConfig::validate() const {
  if (epochs < 0) throw Error(Status::bad_argument, "train: epochs = " + std::to_string(epochs) + " must be >= 0");
  if (batch < 2)
    throw Error(Status::bad_argument,
                "train: batch = " + std::to_string(batch) + " must be >= 2 (BatchNorm needs batch statistics)");
  if (threads < 1) throw Error(Status::bad_argument, "train: threads = " + std::to_string(threads) + " must be >= 1");
  optimizer.validate();
}

Trainer::Trainer(PredictorNet<float>& net, const TrainConfig& config)
    : net_(net), config_(config), optimizer_(config.optimizer, net.params().size()), shuffle_state_(config.seed) {
  config_.validate();
  net_.set_threads(config_.threads);
}

float Trainer::step(const float* u, const int32_t* labels, int n) {
  const int k = net_.shape().classes;
  for (int i = 0; i < n; ++i)
    if (labels[i] < 0 || labels[i] >= k)
      throw Error(Status::bad_argument,
                  "train: label " + std::to_string(labels[i]) + " is not a class index in [0, " + std::to_string(k) + ")");
  const size_t nk = static_cast<size_t>(n) * k;
  if (logits_.size() < nk) {
    logits_.resize(nk);
    probs_.resize(nk);
    dlogits_.resize(nk);
  }
  net_.forward_train(n, u, logits_.data());
  const float loss = softmax_xent_forward<float>(n, k, logits_.data(), labels, probs_.data(), config_.threads);
  softmax_xent_backward<float>(n, k, probs_.data(), labels, dlogits_.data(), config_.threads);
  net_.backward(dlogits_.data(), nullptr);
  optimizer_.step(net_.params().data(), net_.grads().data(), config_.threads);
  return loss;
}

double Trainer::fit(const float* u, const int32_t* labels, int64_t count) {
  const int e = net_.shape().embed;
  std::vector<int64_t> order(static_cast<size_t>(count));
  double last = std::numeric_limits<double>::quiet_NaN();
  for (int epoch = 0; epoch < config_.epochs; ++epoch) {
    std::iota(order.begin(), order.end(), int64_t{0});
    // One generator per epoch, derived from the seed and the epochs already run: a fit() of
    // 2 epochs then one of 3 shuffles like one of 5.
    Rng rng(shuffle_state_);
    shuffle_state_ = rng.next();
    rng.shuffle(order);
    double sum = 0;
    int64_t seen = 0;
    for (int64_t start = 0; start < count; start += config_.batch) {
      const int n = static_cast<int>(std::min<int64_t>(config_.batch, count - start));
      if (n < 2) break;  // BatchNorm cannot train on a batch of one
      batch_u_.resize(static_cast<size_t>(n) * e);
      batch_labels_.resize(n);
      for (int i = 0; i < n; ++i) {
        const int64_t src = order[start + i];
        std::copy(u + src * e, u + (src + 1) * e, batch_u_.begin() + static_cast<size_t>(i) * e);
        batch_labels_[i] = labels[src];
      }
      sum += static_cast<double>(step(batch_u_.data(), batch_labels_.data(), n)) * n;
      seen += n;
    }
    if (seen > 0) last = sum / seen;
  }
  return last;
}

std::vector<float> predict_probs(PredictorNet<float>& net, const float* u, int64_t count, int chunk) {
  const int e = net.shape().embed, k = net.shape().classes;
  std::vector<float> probs(static_cast<size_t>(count) * k);
  for (int64_t start = 0; start < count; start += chunk) {
    const int n = static_cast<int>(std::min<int64_t>(chunk, count - start));
    float* dst = probs.data() + static_cast<size_t>(start) * k;
    net.forward_eval(n, u + start * e, dst);
    softmax_rows<float>(n, k, dst, net.threads());
  }
  return probs;
}

double accuracy(const std::vector<float>& probs, int k, const std::vector<int32_t>& labels) {
  int64_t hit = 0, total = 0;
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0) continue;
    const float* p = probs.data() + i * k;
    const int arg = static_cast<int>(std::max_element(p, p + k) - p);
    hit += arg == labels[i];
    ++total;
  }
  return total ? static_cast<double>(hit) / total : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace train
}  // namespace m2d

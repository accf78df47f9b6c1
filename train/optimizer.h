// Adam and SGD with momentum over one flat parameter buffer, with torch.optim's exact update
// rules (weight decay is L2 added to the gradient, as in torch.optim.Adam / SGD, not AdamW).
// One fused pass over memory per step; elements are independent, so threads never change a bit.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace m2d {
namespace train {

enum class OptimizerKind { adam, sgd };

struct OptimizerConfig {
  OptimizerKind kind = OptimizerKind::adam;
  double lr = 1e-3;             // > 0
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;  // Adam
  double momentum = 0.9;        // SGD, in [0, 1); 0 = plain SGD
  double weight_decay = 0.0;    // >= 0
  // Throws Error(bad_argument) naming the option.
  void validate() const;
};

// "adam" | "sgd"; throws Error(bad_argument) otherwise.
OptimizerKind parse_optimizer(const std::string& name);

template <class T>
class Optimizer {
 public:
  Optimizer(const OptimizerConfig& config, size_t count);
  // w -= update(g); g is not modified.
  void step(T* w, const T* g, int threads);
  long steps() const { return t_; }
  void reset();

 private:
  OptimizerConfig config_;
  size_t count_;
  std::vector<T> m_, v_;  // Adam moments, or the SGD momentum buffer in m_
  long t_ = 0;
};

extern template class Optimizer<float>;
extern template class Optimizer<double>;

}  // namespace train
}  // namespace m2d

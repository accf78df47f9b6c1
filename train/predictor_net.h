// The predictor P (SPEC §2) as a trainable network: parameters, BatchNorm running statistics,
// forward in training mode (batch statistics, keeps activations), backward (every parameter's
// gradient), forward in eval mode (running statistics), seeded initialisation.
// Tensor names are docs/tensor_names.md's `predictor.*` names. T = float trains; T = double is
// for the finite-difference checks. One object is used by one thread at a time; `threads` is the
// OpenMP team size of every parallel loop inside it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nets/model_config.h"

namespace m2d {
namespace train {

struct PredictorShape {
  int embed = 512;      // E: width of u
  int hidden = 1024;    // H: Res-Att inner width
  int se = 16;          // S: gate bottleneck
  int blocks = 3;       // Res-Att blocks
  int classes = 1101;   // K
  bool shortcut = true;

  static PredictorShape from(const ArchConfig& arch);
  // Throws Error(bad_argument) naming the field when a size is not positive.
  void validate() const;
};

// One named tensor inside a flat buffer.
struct NamedSlice {
  std::string name;              // e.g. "predictor.blocks.0.fc1.weight"
  std::vector<int64_t> shape;
  size_t offset = 0;
  size_t size = 0;
};

template <class T>
class PredictorNet {
 public:
  explicit PredictorNet(const PredictorShape& shape);

  const PredictorShape& shape() const { return shape_; }
  // Trainable parameters (weights, biases, BN γ/β) in canonical order, and their gradients.
  const std::vector<NamedSlice>& param_slices() const { return params_; }
  std::vector<T>& params() { return w_; }
  const std::vector<T>& params() const { return w_; }
  const std::vector<T>& grads() const { return g_; }
  std::vector<T>& grads() { return g_; }
  // BN running_mean / running_var, in canonical order.
  const std::vector<NamedSlice>& buffer_slices() const { return buffers_; }
  std::vector<T>& buffers() { return running_; }
  const std::vector<T>& buffers() const { return running_; }
  // Both lists, for lookup by name; null when absent.
  const NamedSlice* find(const std::string& name, bool* is_buffer = nullptr) const;

  // torch's defaults: Linear weight and bias U(-1/√fan_in, 1/√fan_in) (kaiming_uniform with
  // a = √5), BN γ = 1, β = 0, running mean 0, var 1. Same seed, same numbers, any machine.
  void init(uint64_t seed);

  void set_threads(int threads) { threads_ = threads < 1 ? 1 : threads; }
  int threads() const { return threads_; }
  // BN momentum for the running statistics (torch: 0.1); 0 freezes them (gradient checks).
  void set_bn_momentum(double m) { bn_momentum_ = m; }

  // Training mode: u [n, E] → logits [n, K]; keeps what backward() needs. n >= 2 (batch stats).
  void forward_train(int n, const T* u, T* logits);
  // From dlogits [n, K] of the last forward_train: writes every parameter gradient into grads()
  // (overwriting) and, when du is non-null, dL/du [n, E].
  void backward(const T* dlogits, T* du = nullptr);
  // Eval mode (running statistics): u [n, E] → logits [n, K]. Any n >= 1. Const: it keeps
  // nothing (uses its own scratch, so concurrent eval calls on one object are not allowed).
  void forward_eval(int n, const T* u, T* logits);

 private:
  struct Block {
    size_t fc1_w, fc1_b, bn1_w, bn1_b, fc2_w, fc2_b, bn2_w, bn2_b, sed_w, sed_b, seu_w, seu_b;
    size_t bn1_mean, bn1_var, bn2_mean, bn2_var;
  };
  // Activations of one forward_train, [n, width] each.
  struct Saved {
    std::vector<T> x;       // block input
    std::vector<T> xhat1, rstd1, z1;  // fc1 → BN1 (x̂, 1/σ) → ReLU output z1 [n,H]
    std::vector<T> xhat2, rstd2, h;   // fc2 → BN2 → ReLU output h [n,E]
    std::vector<T> q;       // ReLU(se_down h) [n,S]
    std::vector<T> s;       // sigmoid(se_up q) [n,E]
  };

  size_t add_param(const std::string& name, std::vector<int64_t> shape);
  size_t add_buffer(const std::string& name, std::vector<int64_t> shape);
  void reserve(int n);

  PredictorShape shape_;
  std::vector<NamedSlice> params_, buffers_;
  std::vector<T> w_, g_, running_;
  size_t in_w_ = 0, in_b_ = 0, out_w_ = 0, out_b_ = 0;
  std::vector<Block> blocks_;
  int threads_ = 1;
  double bn_momentum_ = 0.1;

  int n_ = 0, capacity_ = 0;
  std::vector<T> u_;            // input of the last forward_train [n,E]
  std::vector<Saved> saved_;    // per block
  std::vector<T> y_last_;       // last block output [n,E]
  std::vector<T> scratch_, tmp_a_, tmp_b_, tmp_c_, tmp_d_;
};

extern template class PredictorNet<float>;
extern template class PredictorNet<double>;

}  // namespace train
}  // namespace m2d

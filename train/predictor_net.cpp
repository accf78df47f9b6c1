#include "train/predictor_net.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.h"
#include "train/layers.h"
#include "train/rng.h"

namespace m2d {
namespace train {

PredictorShape PredictorShape::from(const ArchConfig& arch) {
  PredictorShape s;
  s.embed = arch.embed_dim;
  s.hidden = arch.predictor_hidden;
  s.se = arch.se_width;
  s.blocks = arch.resatt_blocks;
  s.classes = arch.num_classes;
  s.shortcut = arch.resatt_shortcut;
  return s;
}

void PredictorShape::validate() const {
  auto check = [](int v, const char* name, int lo) {
    if (v < lo)
      throw Error(Status::bad_argument,
                  std::string("predictor: ") + name + " = " + std::to_string(v) + " must be >= " + std::to_string(lo));
  };
  check(embed, "embed_dim", 1);
  check(hidden, "predictor_hidden", 1);
  check(se, "se_width", 1);
  check(blocks, "resatt_blocks", 0);
  check(classes, "num_classes", 2);
}

template <class T>
size_t PredictorNet<T>::add_param(const std::string& name, std::vector<int64_t> shape) {
  NamedSlice s;
  s.name = name;
  s.size = 1;
  for (int64_t d : shape) s.size *= static_cast<size_t>(d);
  s.shape = std::move(shape);
  s.offset = w_.size();
  w_.resize(w_.size() + s.size);
  params_.push_back(std::move(s));
  return params_.back().offset;
}

template <class T>
size_t PredictorNet<T>::add_buffer(const std::string& name, std::vector<int64_t> shape) {
  NamedSlice s;
  s.name = name;
  s.size = 1;
  for (int64_t d : shape) s.size *= static_cast<size_t>(d);
  s.shape = std::move(shape);
  s.offset = running_.size();
  running_.resize(running_.size() + s.size);
  buffers_.push_back(std::move(s));
  return buffers_.back().offset;
}

template <class T>
PredictorNet<T>::PredictorNet(const PredictorShape& shape) : shape_(shape) {
  shape_.validate();
  const int64_t e = shape_.embed, h = shape_.hidden, s = shape_.se, k = shape_.classes;
  in_w_ = add_param("predictor.input.weight", {e, e});
  in_b_ = add_param("predictor.input.bias", {e});
  for (int r = 0; r < shape_.blocks; ++r) {
    const std::string p = "predictor.blocks." + std::to_string(r) + ".";
    Block b;
    b.fc1_w = add_param(p + "fc1.weight", {h, e});
    b.fc1_b = add_param(p + "fc1.bias", {h});
    b.bn1_w = add_param(p + "bn1.weight", {h});
    b.bn1_b = add_param(p + "bn1.bias", {h});
    b.bn1_mean = add_buffer(p + "bn1.running_mean", {h});
    b.bn1_var = add_buffer(p + "bn1.running_var", {h});
    b.fc2_w = add_param(p + "fc2.weight", {e, h});
    b.fc2_b = add_param(p + "fc2.bias", {e});
    b.bn2_w = add_param(p + "bn2.weight", {e});
    b.bn2_b = add_param(p + "bn2.bias", {e});
    b.bn2_mean = add_buffer(p + "bn2.running_mean", {e});
    b.bn2_var = add_buffer(p + "bn2.running_var", {e});
    b.sed_w = add_param(p + "se_down.weight", {s, e});
    b.sed_b = add_param(p + "se_down.bias", {s});
    b.seu_w = add_param(p + "se_up.weight", {e, s});
    b.seu_b = add_param(p + "se_up.bias", {e});
    blocks_.push_back(b);
  }
  out_w_ = add_param("predictor.output.weight", {k, e});
  out_b_ = add_param("predictor.output.bias", {k});
  g_.assign(w_.size(), T(0));
  init(0);
}

template <class T>
const NamedSlice* PredictorNet<T>::find(const std::string& name, bool* is_buffer) const {
  for (const NamedSlice& s : params_)
    if (s.name == name) {
      if (is_buffer) *is_buffer = false;
      return &s;
    }
  for (const NamedSlice& s : buffers_)
    if (s.name == name) {
      if (is_buffer) *is_buffer = true;
      return &s;
    }
  return nullptr;
}

template <class T>
void PredictorNet<T>::init(uint64_t seed) {
  Rng rng(seed);
  for (const NamedSlice& s : params_) {
    T* p = w_.data() + s.offset;
    const bool bn = s.name.find(".bn") != std::string::npos;
    if (bn) {
      const bool weight = s.name.size() > 7 && s.name.compare(s.name.size() - 7, 7, ".weight") == 0;
      std::fill(p, p + s.size, weight ? T(1) : T(0));
      continue;
    }
    // Linear weight [out, in] and its bias share fan_in = in; the bias follows its weight.
    const NamedSlice& weight = s.shape.size() == 2 ? s : *(&s - 1);
    const double bound = 1.0 / std::sqrt(static_cast<double>(weight.shape[1]));
    for (size_t i = 0; i < s.size; ++i) p[i] = static_cast<T>(rng.uniform(-bound, bound));
  }
  for (const NamedSlice& s : buffers_) {
    const bool var = s.name.find("running_var") != std::string::npos;
    std::fill(running_.begin() + s.offset, running_.begin() + s.offset + s.size, var ? T(1) : T(0));
  }
}

template <class T>
void PredictorNet<T>::reserve(int n) {
  if (n <= capacity_) return;
  const size_t e = shape_.embed, h = shape_.hidden, s = shape_.se, k = shape_.classes;
  const size_t N = n;
  u_.resize(N * e);
  saved_.resize(shape_.blocks);
  for (Saved& sv : saved_) {
    sv.x.resize(N * e);
    sv.xhat1.resize(N * h);
    sv.rstd1.resize(h);
    sv.z1.resize(N * h);
    sv.xhat2.resize(N * e);
    sv.rstd2.resize(e);
    sv.h.resize(N * e);
    sv.q.resize(N * s);
    sv.s.resize(N * e);
  }
  y_last_.resize(N * e);
  const size_t widest = std::max({e, h, k});
  scratch_.resize(N * 2 * widest);
  tmp_a_.resize(N * widest);
  tmp_b_.resize(N * widest);
  tmp_c_.resize(N * widest);
  tmp_d_.resize(N * widest);
  capacity_ = n;
}

template <class T>
void PredictorNet<T>::forward_train(int n, const T* u, T* logits) {
  if (n < 2)
    throw Error(Status::bad_argument,
                "predictor: a training batch needs at least 2 samples (BatchNorm batch statistics), got " +
                    std::to_string(n));
  reserve(n);
  n_ = n;
  const int e = shape_.embed, h = shape_.hidden, s = shape_.se, k = shape_.classes;
  const size_t ne = static_cast<size_t>(n) * e;
  std::copy(u, u + ne, u_.begin());
  T* x = shape_.blocks > 0 ? saved_[0].x.data() : y_last_.data();
  linear_forward(n, e, e, u, &w_[in_w_], &w_[in_b_], x, scratch_.data(), threads_);
  for (int r = 0; r < shape_.blocks; ++r) {
    const Block& b = blocks_[r];
    Saved& sv = saved_[r];
    T* a = tmp_a_.data();
    linear_forward(n, e, h, sv.x.data(), &w_[b.fc1_w], &w_[b.fc1_b], a, scratch_.data(), threads_);
    batchnorm_train_forward(n, h, a, &w_[b.bn1_w], &w_[b.bn1_b], sv.z1.data(), sv.xhat1.data(), sv.rstd1.data(),
                            &running_[b.bn1_mean], &running_[b.bn1_var], bn_momentum_, true, threads_);
    linear_forward(n, h, e, sv.z1.data(), &w_[b.fc2_w], &w_[b.fc2_b], a, scratch_.data(), threads_);
    batchnorm_train_forward(n, e, a, &w_[b.bn2_w], &w_[b.bn2_b], sv.h.data(), sv.xhat2.data(), sv.rstd2.data(),
                            &running_[b.bn2_mean], &running_[b.bn2_var], bn_momentum_, true, threads_);
    linear_forward(n, e, s, sv.h.data(), &w_[b.sed_w], &w_[b.sed_b], sv.q.data(), scratch_.data(), threads_);
    relu_forward<T>(static_cast<int64_t>(n) * s, sv.q.data());
    linear_forward(n, s, e, sv.q.data(), &w_[b.seu_w], &w_[b.seu_b], sv.s.data(), scratch_.data(), threads_);
    sigmoid_forward<T>(ne, sv.s.data());
    T* y = r + 1 < shape_.blocks ? saved_[r + 1].x.data() : y_last_.data();
    gate_forward<T>(ne, sv.x.data(), sv.h.data(), sv.s.data(), y, shape_.shortcut);
  }
  linear_forward(n, e, k, y_last_.data(), &w_[out_w_], &w_[out_b_], logits, scratch_.data(), threads_);
}

template <class T>
void PredictorNet<T>::backward(const T* dlogits, T* du) {
  if (n_ < 2) throw Error(Status::internal, "predictor: backward() without a forward_train()");
  const int n = n_, e = shape_.embed, h = shape_.hidden, s = shape_.se, k = shape_.classes;
  const size_t ne = static_cast<size_t>(n) * e;
  T* dy = tmp_a_.data();      // dL/d(block output) [n,E]
  T* dx = tmp_b_.data();      // dL/d(block input)  [n,E]
  T* dh = tmp_c_.data();      // [n,E], later dz1 reuses scratch
  T* dg = tmp_d_.data();      // [n,E]
  T* dq = scratch_.data();    // [n,S]
  T* dz1 = scratch_.data() + static_cast<size_t>(n) * std::max(s, 1);  // [n,H]
  linear_backward(n, e, k, y_last_.data(), &w_[out_w_], dlogits, &g_[out_w_], &g_[out_b_], dy, false, threads_);
  for (int r = shape_.blocks - 1; r >= 0; --r) {
    const Block& b = blocks_[r];
    Saved& sv = saved_[r];
    if (shape_.shortcut) std::copy(dy, dy + ne, dx);
    gate_backward<T>(ne, dy, sv.h.data(), sv.s.data(), dh, dg);
    linear_backward(n, s, e, sv.q.data(), &w_[b.seu_w], dg, &g_[b.seu_w], &g_[b.seu_b], dq, false, threads_);
    relu_backward<T>(static_cast<int64_t>(n) * s, sv.q.data(), dq);
    linear_backward(n, e, s, sv.h.data(), &w_[b.sed_w], dq, &g_[b.sed_w], &g_[b.sed_b], dh, true, threads_);
    relu_backward<T>(ne, sv.h.data(), dh);
    batchnorm_backward(n, e, dh, sv.xhat2.data(), sv.rstd2.data(), &w_[b.bn2_w], dh, &g_[b.bn2_w], &g_[b.bn2_b],
                       threads_);
    linear_backward(n, h, e, sv.z1.data(), &w_[b.fc2_w], dh, &g_[b.fc2_w], &g_[b.fc2_b], dz1, false, threads_);
    relu_backward<T>(static_cast<int64_t>(n) * h, sv.z1.data(), dz1);
    batchnorm_backward(n, h, dz1, sv.xhat1.data(), sv.rstd1.data(), &w_[b.bn1_w], dz1, &g_[b.bn1_w],
                       &g_[b.bn1_b], threads_);
    linear_backward(n, e, h, sv.x.data(), &w_[b.fc1_w], dz1, &g_[b.fc1_w], &g_[b.fc1_b], dx, shape_.shortcut,
                    threads_);
    std::swap(dx, dy);
  }
  linear_backward(n, e, e, u_.data(), &w_[in_w_], dy, &g_[in_w_], &g_[in_b_], du, false, threads_);
}

template <class T>
void PredictorNet<T>::forward_eval(int n, const T* u, T* logits) {
  if (n < 1) return;
  reserve(n);
  const int e = shape_.embed, h = shape_.hidden, s = shape_.se, k = shape_.classes;
  const size_t ne = static_cast<size_t>(n) * e;
  // Scratch only: the saved activations of a pending backward() stay intact.
  T* x = tmp_a_.data();
  T* a = tmp_b_.data();
  T* hh = tmp_c_.data();
  T* gate = tmp_d_.data();
  T* ws = scratch_.data();
  std::vector<T> q(static_cast<size_t>(n) * s);
  linear_forward(n, e, e, u, &w_[in_w_], &w_[in_b_], x, ws, threads_);
  for (int r = 0; r < shape_.blocks; ++r) {
    const Block& b = blocks_[r];
    linear_forward(n, e, h, x, &w_[b.fc1_w], &w_[b.fc1_b], a, ws, threads_);
    batchnorm_eval_forward(n, h, a, &w_[b.bn1_w], &w_[b.bn1_b], &running_[b.bn1_mean], &running_[b.bn1_var], a,
                           true, threads_);
    linear_forward(n, h, e, a, &w_[b.fc2_w], &w_[b.fc2_b], hh, ws, threads_);
    batchnorm_eval_forward(n, e, hh, &w_[b.bn2_w], &w_[b.bn2_b], &running_[b.bn2_mean], &running_[b.bn2_var], hh,
                           true, threads_);
    linear_forward(n, e, s, hh, &w_[b.sed_w], &w_[b.sed_b], q.data(), ws, threads_);
    relu_forward<T>(static_cast<int64_t>(n) * s, q.data());
    linear_forward(n, s, e, q.data(), &w_[b.seu_w], &w_[b.seu_b], gate, ws, threads_);
    sigmoid_forward<T>(ne, gate);
    gate_forward<T>(ne, x, hh, gate, x, shape_.shortcut);
  }
  linear_forward(n, e, k, x, &w_[out_w_], &w_[out_b_], logits, ws, threads_);
}

template class PredictorNet<float>;
template class PredictorNet<double>;

}  // namespace train
}  // namespace m2d

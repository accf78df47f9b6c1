#include "train/optimizer.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "kernels/cpu_features.h"
#include "train/optimizer_kernels.h"
#include "train/optimizer_update.h"

namespace m2d {
namespace train {

void OptimizerConfig::validate() const {
  auto fail = [](const std::string& what) { throw Error(Status::bad_argument, "optimizer: " + what); };
  if (!(lr > 0) || !std::isfinite(lr)) fail("lr = " + std::to_string(lr) + " must be a positive number");
  if (!(weight_decay >= 0)) fail("weight_decay = " + std::to_string(weight_decay) + " must be >= 0");
  if (!(momentum >= 0 && momentum < 1)) fail("momentum = " + std::to_string(momentum) + " must be in [0, 1)");
  if (!(beta1 >= 0 && beta1 < 1) || !(beta2 >= 0 && beta2 < 1)) fail("Adam betas must be in [0, 1)");
  if (!(eps > 0)) fail("Adam eps must be > 0");
}

OptimizerKind parse_optimizer(const std::string& name) {
  if (name == "adam") return OptimizerKind::adam;
  if (name == "sgd") return OptimizerKind::sgd;
  throw Error(Status::bad_argument, "optimizer '" + name + "' is not one of adam, sgd");
}

template <class T>
Optimizer<T>::Optimizer(const OptimizerConfig& config, size_t count) : config_(config), count_(count) {
  config_.validate();
  reset();
}

template <class T>
void Optimizer<T>::reset() {
  m_.assign(count_, T(0));
  if (config_.kind == OptimizerKind::adam) v_.assign(count_, T(0));
  t_ = 0;
}

namespace {

// Chunks of a fixed size, one thread each: the split never depends on the team size.
constexpr long kChunk = 1 << 16;

template <class T>
void adam_chunk(long b, long e, T* w, const T* g, T* m, T* v, T b1, T b2, T step, T inv, T eps, T wd) {
  adam_update<T>(b, e, w, g, m, v, b1, b2, step, inv, eps, wd);
}
template <class T>
void sgd_chunk(long b, long e, T* w, const T* g, T* buf, T mu, T lr, T wd, bool first) {
  sgd_update<T>(b, e, w, g, buf, mu, lr, wd, first);
}

#if M2D_HAS_AVX512
template <>
void adam_chunk<float>(long b, long e, float* w, const float* g, float* m, float* v, float b1, float b2, float step,
                       float inv, float eps, float wd) {
  if (cpu_supports(Isa::avx512))
    adam_update_f32_avx512(b, e, w, g, m, v, b1, b2, step, inv, eps, wd);
  else
    adam_update<float>(b, e, w, g, m, v, b1, b2, step, inv, eps, wd);
}
template <>
void sgd_chunk<float>(long b, long e, float* w, const float* g, float* buf, float mu, float lr, float wd, bool first) {
  if (cpu_supports(Isa::avx512))
    sgd_update_f32_avx512(b, e, w, g, buf, mu, lr, wd, first);
  else
    sgd_update<float>(b, e, w, g, buf, mu, lr, wd, first);
}
#endif

}  // namespace

template <class T>
void Optimizer<T>::step(T* w, const T* g, int threads) {
  ++t_;
  const long count = static_cast<long>(count_);
  const long chunks = (count + kChunk - 1) / kChunk;
  const T wd = static_cast<T>(config_.weight_decay);
  T* m = m_.data();
  if (config_.kind == OptimizerKind::adam) {
    // torch.optim.Adam (foreach=False): denom = √v / √(1-β2^t) + eps; w -= lr/(1-β1^t) · m/denom.
    const T b1 = static_cast<T>(config_.beta1), b2 = static_cast<T>(config_.beta2);
    const double bc1 = 1.0 - std::pow(config_.beta1, static_cast<double>(t_));
    const double bc2 = 1.0 - std::pow(config_.beta2, static_cast<double>(t_));
    const T step_size = static_cast<T>(config_.lr / bc1);
    const T inv_sqrt_bc2 = static_cast<T>(1.0 / std::sqrt(bc2));
    const T eps = static_cast<T>(config_.eps);
    T* v = v_.data();
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && chunks > 1)
    for (long c = 0; c < chunks; ++c)
      adam_chunk<T>(c * kChunk, std::min(count, (c + 1) * kChunk), w, g, m, v, b1, b2, step_size, inv_sqrt_bc2, eps,
                    wd);
  } else {
    // torch.optim.SGD, dampening 0: buf = g on the first step, then buf = μ·buf + g; w -= lr·buf.
    const T mu = static_cast<T>(config_.momentum), lr = static_cast<T>(config_.lr);
    const bool first = t_ == 1;
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && chunks > 1)
    for (long c = 0; c < chunks; ++c)
      sgd_chunk<T>(c * kChunk, std::min(count, (c + 1) * kChunk), w, g, m, mu, lr, wd, first);
  }
}

template class Optimizer<float>;
template class Optimizer<double>;

}  // namespace train
}  // namespace m2d

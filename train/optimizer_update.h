// Internal: the element loops of the optimizers, included by optimizer.cpp (portable) and
// optimizer_avx512.cpp (the same loops auto-vectorised with AVX-512 flags). Everything here has
// internal linkage, so the two differently-flagged copies can never be merged by the linker.
#pragma once

#include <cmath>

namespace m2d {
namespace train {
namespace {

struct AdamScalars {
  float beta1, beta2, step_size, inv_sqrt_bc2, eps, weight_decay;
};

template <class T>
void adam_update(long begin, long end, T* __restrict w, const T* __restrict g, T* __restrict m, T* __restrict v,
                 T b1, T b2, T step_size, T inv_sqrt_bc2, T eps, T wd) {
#pragma omp simd
  for (long i = begin; i < end; ++i) {
    const T gi = g[i] + wd * w[i];
    const T mi = b1 * m[i] + (T(1) - b1) * gi;
    const T vi = b2 * v[i] + (T(1) - b2) * gi * gi;
    m[i] = mi;
    v[i] = vi;
    w[i] -= step_size * mi / (std::sqrt(vi) * inv_sqrt_bc2 + eps);
  }
}

template <class T>
void sgd_update(long begin, long end, T* __restrict w, const T* __restrict g, T* __restrict buf, T mu, T lr, T wd,
                bool first) {
  if (mu == T(0)) {
#pragma omp simd
    for (long i = begin; i < end; ++i) w[i] -= lr * (g[i] + wd * w[i]);
    return;
  }
#pragma omp simd
  for (long i = begin; i < end; ++i) {
    const T gi = g[i] + wd * w[i];
    const T bi = first ? gi : mu * buf[i] + gi;
    buf[i] = bi;
    w[i] -= lr * bi;
  }
}

}  // namespace
}  // namespace train
}  // namespace m2d

#include "train/layers.h"

#include <algorithm>
#include <cmath>

#include "train/gemm.h"

namespace m2d {
namespace train {
namespace {

// Feature-parallel loops split the columns into fixed chunks so each feature's reduction over
// rows is one thread's, in ascending row order, whatever the thread count.
constexpr int kFeatureChunk = 64;

inline int chunks_of(int c) { return (c + kFeatureChunk - 1) / kFeatureChunk; }

}  // namespace

template <class T>
void linear_forward(int n, int in, int out, const T* x, const T* w, const T* b, T* y, T* scratch, int threads) {
  // Computed as yᵀ = w · xᵀ: w [out,in] is read in place (row-major A), and only the small
  // activation xᵀ [in,n] is transposed, never the weight.
  T* xt = scratch;
  T* yt = scratch + static_cast<size_t>(in) * n;
  for (int r = 0; r < n; ++r)
    for (int i = 0; i < in; ++i) xt[static_cast<size_t>(i) * n + r] = x[static_cast<size_t>(r) * in + i];
  gemm<T>(Trans::n, Trans::n, out, n, in, w, in, xt, n, yt, n, false, threads);
  for (int r = 0; r < n; ++r) {
    T* yr = y + static_cast<size_t>(r) * out;
    for (int o = 0; o < out; ++o) yr[o] = yt[static_cast<size_t>(o) * n + r] + b[o];
  }
}

template <class T>
void linear_backward(int n, int in, int out, const T* x, const T* w, const T* dy, T* dw, T* db, T* dx,
                     bool accumulate_dx, int threads) {
  gemm<T>(Trans::t, Trans::n, out, in, n, dy, out, x, in, dw, in, false, threads);
  for (int o = 0; o < out; ++o) db[o] = T(0);
  for (int r = 0; r < n; ++r) {
    const T* dyr = dy + static_cast<size_t>(r) * out;
    for (int o = 0; o < out; ++o) db[o] += dyr[o];
  }
  if (dx) gemm<T>(Trans::n, Trans::n, n, in, out, dy, out, w, in, dx, in, accumulate_dx, threads);
}

template <class T>
void batchnorm_train_forward(int n, int c, const T* x, const T* gamma, const T* beta, T* y, T* xhat, T* rstd,
                             T* running_mean, T* running_var, double momentum, bool relu, int threads) {
  const int chunks = chunks_of(c);
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && chunks > 1)
  for (int ch = 0; ch < chunks; ++ch) {
    const int c0 = ch * kFeatureChunk, c1 = std::min(c, c0 + kFeatureChunk), w = c1 - c0;
    T mean[kFeatureChunk], var[kFeatureChunk];
    for (int j = 0; j < w; ++j) mean[j] = var[j] = T(0);
    for (int r = 0; r < n; ++r) {
      const T* xr = x + static_cast<size_t>(r) * c + c0;
      for (int j = 0; j < w; ++j) mean[j] += xr[j];
    }
    for (int j = 0; j < w; ++j) mean[j] /= T(n);
    // Two passes (mean, then squared deviations): no cancellation for large offsets.
    for (int r = 0; r < n; ++r) {
      const T* xr = x + static_cast<size_t>(r) * c + c0;
      for (int j = 0; j < w; ++j) {
        const T d = xr[j] - mean[j];
        var[j] += d * d;
      }
    }
    for (int j = 0; j < w; ++j) {
      const T biased = var[j] / T(n);
      rstd[c0 + j] = T(1) / std::sqrt(biased + T(kBatchNormEps));
      if (running_mean) {
        running_mean[c0 + j] = T(1 - momentum) * running_mean[c0 + j] + T(momentum) * mean[j];
        running_var[c0 + j] = T(1 - momentum) * running_var[c0 + j] + T(momentum) * (var[j] / T(n - 1));
      }
    }
    for (int r = 0; r < n; ++r) {
      const size_t base = static_cast<size_t>(r) * c + c0;
      for (int j = 0; j < w; ++j) {
        const T xh = (x[base + j] - mean[j]) * rstd[c0 + j];
        xhat[base + j] = xh;
        const T v = gamma[c0 + j] * xh + beta[c0 + j];
        y[base + j] = relu && v < T(0) ? T(0) : v;
      }
    }
  }
}

template <class T>
void batchnorm_backward(int n, int c, const T* dy, const T* xhat, const T* rstd, const T* gamma, T* dx, T* dgamma,
                        T* dbeta, int threads) {
  const int chunks = chunks_of(c);
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && chunks > 1)
  for (int ch = 0; ch < chunks; ++ch) {
    const int c0 = ch * kFeatureChunk, c1 = std::min(c, c0 + kFeatureChunk), w = c1 - c0;
    T sum_dy[kFeatureChunk], sum_dy_xhat[kFeatureChunk];
    for (int j = 0; j < w; ++j) sum_dy[j] = sum_dy_xhat[j] = T(0);
    for (int r = 0; r < n; ++r) {
      const size_t base = static_cast<size_t>(r) * c + c0;
      for (int j = 0; j < w; ++j) {
        sum_dy[j] += dy[base + j];
        sum_dy_xhat[j] += dy[base + j] * xhat[base + j];
      }
    }
    for (int j = 0; j < w; ++j) {
      dgamma[c0 + j] = sum_dy_xhat[j];
      dbeta[c0 + j] = sum_dy[j];
    }
    // dx = γ·rstd/n · (n·dy − Σdy − x̂·Σ(dy·x̂))
    for (int r = 0; r < n; ++r) {
      const size_t base = static_cast<size_t>(r) * c + c0;
      for (int j = 0; j < w; ++j) {
        const T scale = gamma[c0 + j] * rstd[c0 + j] / T(n);
        dx[base + j] = scale * (T(n) * dy[base + j] - sum_dy[j] - xhat[base + j] * sum_dy_xhat[j]);
      }
    }
  }
}

template <class T>
void batchnorm_eval_forward(int n, int c, const T* x, const T* gamma, const T* beta, const T* running_mean,
                            const T* running_var, T* y, bool relu, int threads) {
  std::vector<T> scale(c), shift(c);
  for (int j = 0; j < c; ++j) {
    scale[j] = gamma[j] / std::sqrt(running_var[j] + T(kBatchNormEps));
    shift[j] = beta[j] - running_mean[j] * scale[j];
  }
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && n > 1)
  for (int r = 0; r < n; ++r) {
    const size_t base = static_cast<size_t>(r) * c;
    for (int j = 0; j < c; ++j) {
      const T v = x[base + j] * scale[j] + shift[j];
      y[base + j] = relu && v < T(0) ? T(0) : v;
    }
  }
}

template <class T>
void relu_forward(int64_t count, T* x) {
  for (int64_t i = 0; i < count; ++i) x[i] = x[i] < T(0) ? T(0) : x[i];
}

template <class T>
void relu_backward(int64_t count, const T* y, T* dy) {
  for (int64_t i = 0; i < count; ++i) dy[i] = y[i] > T(0) ? dy[i] : T(0);
}

template <class T>
void sigmoid_forward(int64_t count, T* x) {
  for (int64_t i = 0; i < count; ++i) x[i] = T(1) / (T(1) + std::exp(-x[i]));
}

template <class T>
void gate_forward(int64_t count, const T* x, const T* h, const T* s, T* y, bool shortcut) {
  if (shortcut)
    for (int64_t i = 0; i < count; ++i) y[i] = x[i] + h[i] * s[i];
  else
    for (int64_t i = 0; i < count; ++i) y[i] = h[i] * s[i];
}

template <class T>
void gate_backward(int64_t count, const T* dy, const T* h, const T* s, T* dh, T* dg) {
  for (int64_t i = 0; i < count; ++i) {
    const T g = dy[i];
    dg[i] = g * h[i] * s[i] * (T(1) - s[i]);
    dh[i] = g * s[i];
  }
}

template <class T>
void softmax_rows(int n, int k, T* x, int threads) {
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && n > 1)
  for (int r = 0; r < n; ++r) {
    T* xr = x + static_cast<size_t>(r) * k;
    T mx = xr[0];
    for (int j = 1; j < k; ++j) mx = std::max(mx, xr[j]);
    T sum = T(0);
    for (int j = 0; j < k; ++j) {
      xr[j] = std::exp(xr[j] - mx);
      sum += xr[j];
    }
    const T inv = T(1) / sum;
    for (int j = 0; j < k; ++j) xr[j] *= inv;
  }
}

template <class T>
T softmax_xent_forward(int n, int k, const T* logits, const int32_t* labels, T* probs, int threads) {
  std::copy(logits, logits + static_cast<size_t>(n) * k, probs);
  softmax_rows(n, k, probs, threads);
  // log p computed from the logits (log-sum-exp), not from the rounded probability.
  double loss = 0;
  for (int r = 0; r < n; ++r) {
    const T* lr = logits + static_cast<size_t>(r) * k;
    T mx = lr[0];
    for (int j = 1; j < k; ++j) mx = std::max(mx, lr[j]);
    double sum = 0;
    for (int j = 0; j < k; ++j) sum += std::exp(static_cast<double>(lr[j] - mx));
    loss += std::log(sum) + static_cast<double>(mx) - static_cast<double>(lr[labels[r]]);
  }
  return static_cast<T>(loss / n);
}

template <class T>
void softmax_xent_backward(int n, int k, const T* probs, const int32_t* labels, T* dlogits, int threads) {
  const T inv_n = T(1) / T(n);
  for (int r = 0; r < n; ++r) {
    const size_t base = static_cast<size_t>(r) * k;
    for (int j = 0; j < k; ++j) dlogits[base + j] = probs[base + j] * inv_n;
    dlogits[base + labels[r]] -= inv_n;
  }
}

#define M2D_INSTANTIATE(T)                                                                                     \
  template void linear_forward<T>(int, int, int, const T*, const T*, const T*, T*, T*, int);                  \
  template void linear_backward<T>(int, int, int, const T*, const T*, const T*, T*, T*, T*, bool, int);       \
  template void batchnorm_train_forward<T>(int, int, const T*, const T*, const T*, T*, T*, T*, T*, T*, double, \
                                           bool, int);                                                         \
  template void batchnorm_backward<T>(int, int, const T*, const T*, const T*, const T*, T*, T*, T*, int);      \
  template void batchnorm_eval_forward<T>(int, int, const T*, const T*, const T*, const T*, const T*, T*,      \
                                          bool, int);                                                          \
  template void relu_forward<T>(int64_t, T*);                                                                  \
  template void relu_backward<T>(int64_t, const T*, T*);                                                       \
  template void sigmoid_forward<T>(int64_t, T*);                                                               \
  template void gate_forward<T>(int64_t, const T*, const T*, const T*, T*, bool);                              \
  template void gate_backward<T>(int64_t, const T*, const T*, const T*, T*, T*);                               \
  template T softmax_xent_forward<T>(int, int, const T*, const int32_t*, T*, int);                             \
  template void softmax_xent_backward<T>(int, int, const T*, const int32_t*, T*, int);                         \
  template void softmax_rows<T>(int, int, T*, int);

M2D_INSTANTIATE(float)
M2D_INSTANTIATE(double)
#undef M2D_INSTANTIATE

}  // namespace train
}  // namespace m2d

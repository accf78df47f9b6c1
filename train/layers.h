// Forward and backward passes of the predictor's layers (SPEC §2, P), for training.
// Activations are row-major [n, c] (one sample per row). Every function takes `threads`
// and keeps its reductions in a fixed order (rows ascending, one thread per feature chunk), so
// results depend only on the inputs. T is float (training) or double (gradient checks).
// Forward functions write what their backward needs (karpathy/llm.c style: BN keeps x̂ and
// 1/σ), and backward functions take exactly that.
#pragma once

#include <cstdint>
#include <vector>

namespace m2d {
namespace train {

constexpr double kBatchNormEps = 1e-5;       // SPEC §2
constexpr double kBatchNormMomentum = 0.1;   // torch's default: running = (1-m)·running + m·batch

// y[n,out] = x[n,in] · wᵀ + b, w [out,in] (torch's Linear). `scratch` >= in·n + out·n elements.
template <class T>
void linear_forward(int n, int in, int out, const T* x, const T* w, const T* b, T* y, T* scratch, int threads);

// dw[out,in] = dyᵀ·x and db[out] = Σ_rows dy (both overwritten); dx[n,in] = dy·w, added to dx
// when `accumulate_dx` (a residual branch), skipped when dx is null.
template <class T>
void linear_backward(int n, int in, int out, const T* x, const T* w, const T* dy, T* dw, T* db, T* dx,
                     bool accumulate_dx, int threads);

// BatchNorm1d in training mode over the batch: y = γ·x̂ + β with x̂ = (x-μ)/√(σ²+eps), σ² the
// biased batch variance; keeps x̂ [n,c] and rstd [c]; updates running_mean/var (unbiased
// variance) with `momentum` when they are non-null. Then ReLU when `relu`. n >= 2.
template <class T>
void batchnorm_train_forward(int n, int c, const T* x, const T* gamma, const T* beta, T* y, T* xhat, T* rstd,
                             T* running_mean, T* running_var, double momentum, bool relu, int threads);

// Given dy = dL/dy (already masked by the ReLU when there was one): dgamma, dbeta [c]
// (overwritten) and dx [n,c] (overwritten; may alias dy).
template <class T>
void batchnorm_backward(int n, int c, const T* dy, const T* xhat, const T* rstd, const T* gamma, T* dx, T* dgamma,
                        T* dbeta, int threads);

// BatchNorm1d in eval mode (running statistics), then ReLU when `relu`. y may alias x.
template <class T>
void batchnorm_eval_forward(int n, int c, const T* x, const T* gamma, const T* beta, const T* running_mean,
                            const T* running_var, T* y, bool relu, int threads);

// In place: x = max(x, 0).
template <class T>
void relu_forward(int64_t count, T* x);
// dy *= (y > 0), with y the ReLU's output.
template <class T>
void relu_backward(int64_t count, const T* y, T* dy);
// In place: x = 1/(1+e^-x).
template <class T>
void sigmoid_forward(int64_t count, T* x);

// The Res-Att gate and shortcut: y = x + h⊙s (or h⊙s without the shortcut); s = sigmoid output.
template <class T>
void gate_forward(int64_t count, const T* x, const T* h, const T* s, T* y, bool shortcut);
// From dy: dh = dy⊙s (overwritten), dg = dy⊙h⊙s(1-s), the gradient at the sigmoid's input
// (overwritten). The shortcut's dx = dy is the caller's (it is dy itself).
template <class T>
void gate_backward(int64_t count, const T* dy, const T* h, const T* s, T* dh, T* dg);

// Mean softmax cross-entropy over n rows of k logits; labels in [0,k). Writes the softmax to
// `probs` [n,k] and returns the mean loss.
template <class T>
T softmax_xent_forward(int n, int k, const T* logits, const int32_t* labels, T* probs, int threads);
// dlogits = (probs - onehot(labels)) / n.
template <class T>
void softmax_xent_backward(int n, int k, const T* probs, const int32_t* labels, T* dlogits, int threads);

// Row-wise softmax (inference), in place.
template <class T>
void softmax_rows(int n, int k, T* x, int threads);

}  // namespace train
}  // namespace m2d

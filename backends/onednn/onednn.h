// The oneDNN backend (-DM2D_WITH_ONEDNN=ON, Debian's libdnnl-dev 2.6): convolutions and
// transposed convolutions through oneDNN on m2d's plain NCHW (NCW) buffers, for comparison with
// m2d's own engine (m2d-bench --backend fast,onednn). Built only with the option; nets/ reaches it
// through nets/onednn_layers.h, which compiles in both builds.
//
// Ownership and threads:
//  - Engine: one per Model. The CPU engine and a cache of primitives, one per (layer weights,
//    geometry, batch n, thread count), created on first use: oneDNN convolution primitives fix
//    the batch and (OpenMP runtime) the thread count at creation. Each entry holds the weights
//    in the layout oneDNN chose (format `any`): the layer's own buffer when that is the plain
//    layout (no copy), else a copy reordered once, shared by the layer's entries of that layout. The cache is guarded by a mutex (held for the lookup,
//    and for the creation on a miss); entries are immutable once inserted and never erased, so
//    executing them needs no lock. Several sessions on several threads may use one Engine.
//  - Session: one per run (Model::run call), never shared between threads: its own stream, the
//    run's thread count (set on the calling thread's OpenMP ICV for the session's lifetime and
//    restored after: no process-wide setting) and the scratchpad (user mode: the caller's
//    memory, or a buffer of the session's own when that is too small).
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "kernels/activation.h"

namespace m2d::onednn {

// One layer's geometry, batch left open. Conv weights [c_out][c_in][kh][kw] (OIHW); transposed
// conv weights PyTorch's [c_in][c_out][kh][kw]. one_d: NCW tensors, h = kh = 1, pad_y = 0.
// Transposed: out = (in - 1) * stride - 2 * pad + k (no output padding).
struct ConvSpec {
  bool transposed = false;
  bool one_d = false;
  int c_in = 0, h = 1, w = 0, c_out = 0, kh = 1, kw = 1, stride = 1, pad_y = 0, pad_x = 0;
  bool has_bias = false;
  bool has_residual = false;  // dst = act(conv + bias + residual)
  Activation act = Activation::none;
  int out_h() const;
  int out_w() const;
};

// How a residual is added. separate (the default): the primitive adds the bias only, then one
// pass over dst adds the residual and applies the activation. sum / binary: oneDNN post-ops
// (the residual copied into dst then a sum post-op; or a binary-add post-op reading it in
// place): fused, but with plain NCHW oneDNN 2.6 picks x64:gemm:jit, whose residual post-ops
// measured 2-180x slower than the convolution (docs/decisions/003-onednn-backend.md).
enum class ResidualMode { separate, sum, binary };

class Engine {
 public:
  explicit Engine(ResidualMode residual = ResidualMode::separate);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;
  // The largest scratchpad any cached primitive needs (bytes): what a run should bring.
  size_t scratchpad_bytes() const;
  // Implementation names of the cached primitives ("E.s0.conv1 bs8 t2: brg:avx512_core"), sorted.
  std::vector<std::string> implementations() const;

  struct Impl;

 private:
  friend class Session;
  std::unique_ptr<Impl> impl_;
};

class Session {
 public:
  // scratch: memory for the primitives' scratchpads (may be null / too small: the session then
  // allocates its own, once). threads >= 1.
  Session(const Engine& engine, int threads, void* scratch, size_t scratch_bytes);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  int threads() const { return threads_; }
  // dst = act(conv(src, weights) + bias + residual), n images. The layer is known by `name` and
  // the address of its weights: they must stay alive and unchanged while the Engine lives (a
  // Model's layers do); they are read once, when the layer's primitive is created. bias null
  // when !spec.has_bias, residual null when !spec.has_residual.
  // Throws Error(unsupported) naming the layer when oneDNN rejects the geometry.
  void conv(const std::string& name, const ConvSpec& spec, int n, const float* weights, const float* bias,
            const float* src, const float* residual, float* dst);
  // The same in int8, as m2d's int8 layers run (docs/precision.md): src quantised with
  // `input_scale` (zero point 0: u8; 128: s8, the same 256 levels), the weights per output
  // channel symmetric s8 (max |w| / 127, requantised from the folded fp32 weights, which are
  // the file's int8 values times their scales), s32 accumulation, dequantised to fp32 by the
  // primitive's output scales. src reaches oneDNN's int8 layout through a quantising reorder and
  // dst comes back to NCHW through another: m2d's graph hands every layer fp32 NCHW, as the
  // fp32 entry point does.
  void conv_int8(const std::string& name, const ConvSpec& spec, int n, const float* weights, const float* bias,
                 float input_scale, int input_zero_point, const float* src, const float* residual, float* dst);

  struct Impl;

 private:
  const Engine& engine_;
  int threads_;
  int saved_threads_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace m2d::onednn

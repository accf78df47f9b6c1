// How a run executes: the reference kernels one after another, or the fast backend (packed
// weights, the best engine the CPU runs up to a cap, each layer split across `threads`).
// An ExecContext is built per run by Model::run and passed down to every layer's run(); null
// means the reference path. It owns nothing: scratch is a slice of the caller's Workspace.
#pragma once

#include <cstddef>
#include <string>

#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"

#if defined(_OPENMP)
#include <omp.h>
#endif

namespace m2d {

namespace onednn {
class Engine;
class Session;
}  // namespace onednn

enum class Backend : int {
  reference = 0,  // plain loops, one thread per chunk of the batch (the yardstick)
  fast = 1,       // packed weights, SIMD engines, every layer split across the threads
  onednn = 2,     // the fast backend with the convolutions through oneDNN (-DM2D_WITH_ONEDNN=ON only)
};

// "reference" | "fast" | "onednn" (nets/backend.cpp). Throws Error(bad_argument) for another
// name, Error(unsupported) for "onednn" in a build without oneDNN.
Backend parse_backend(const std::string& name);
const char* backend_name(Backend b);

struct ExecContext {
  int threads = 1;
  Isa isa = Isa::scalar;      // the engine every fast layer uses (<= best_isa())
  float* scratch = nullptr;   // threads * scratch_stride floats, 64-byte aligned
  size_t scratch_stride = 0;  // floats per thread, a multiple of 16
  onednn::Session* dnnl = nullptr;  // Backend::onednn: the run's session (nets/onednn_layers.h)
  // One layer's weights widened from 16 bits (nets/layers.h HalfPanels), shared by the threads;
  // null when the model has no 16-bit weights.
  float* weights = nullptr;
  size_t weights_floats = 0;
};

// Runs body(split, scratch) on every thread of one parallel region (no region for 1 thread).
// Every layer is one region: the region's end is the barrier between layers.
template <class Body>
void exec_parallel(const ExecContext& ctx, Body&& body) {
#if defined(_OPENMP)
  if (ctx.threads > 1) {
#pragma omp parallel num_threads(ctx.threads)
    {
      const int t = omp_get_thread_num();
      body(ThreadSplit{t, omp_get_num_threads()}, ctx.scratch + ctx.scratch_stride * size_t(t));
    }
    return;
  }
#endif
  body(ThreadSplit{0, 1}, ctx.scratch);
}

}  // namespace m2d

// How a run executes: the reference kernels one after another, or the fast backend (packed
// weights, the best engine the CPU runs up to a cap, each layer split across `threads`).
// An ExecContext is built per run by Model::run and passed down to every layer's run(); null
// means the reference path. It owns nothing: scratch is a slice of the caller's Workspace.
#pragma once

#include <cstddef>
#include <string>
#include <utility>

#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"
#include "kernels/work_claims.h"
#include "nets/team_barrier.h"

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

// The arithmetic of the fast backend's convolutions and linear layers (docs/precision.md):
// fp32; or bf16 weights and bf16-rounded layer inputs with fp32 sums and epilogues (E and P; the
// decoders stay fp32); or int8: s8 weights with per-channel scales and u8 layer inputs with the
// activation scales a quantised weight file carries (m2d-convert quantize), s32 sums, fp32
// epilogues. Chosen when the model is loaded (LoadOptions::storage.precision).
enum class Precision : int { fp32 = 0, bf16 = 1, int8 = 2 };
// "fp32" | "bf16" | "int8" (nets/backend.cpp); throws Error(bad_argument) for another name.
Precision parse_precision(const std::string& name);
const char* precision_name(Precision p);
// Whether this CPU and build run `p` with its own kernels (bf16: AVX-512 BF16, int8: AVX-512
// VNNI); a model loaded
// for a precision the CPU lacks runs fp32 instead (Model::precision, precision_fallback_message).
bool precision_runs(Precision p);
// The line a tool prints when `asked` falls back to fp32 here: what is missing and what runs.
std::string precision_fallback_message(Precision asked);

// "reference" | "fast" | "onednn" (nets/backend.cpp). Throws Error(bad_argument) for another
// name, Error(unsupported) for "onednn" in a build without oneDNN.
Backend parse_backend(const std::string& name);
const char* backend_name(Backend b);

// The claim counters of a team's balanced calls (exec_parallel_balanced): two slots used in turn.
// Call c uses slot c % 2, and each thread zeroes its own counter of the other slot as it starts
// call c, for call c + 1: the barrier after call c - 1 has freed that slot, and the barrier after
// call c orders the zeroing before anyone claims from it.
struct TeamClaims {
  WorkClaims slot[2];
  struct alignas(64) Calls {
    int64_t count = 0;  // balanced calls this thread has started
  };
  Calls calls[WorkClaims::kMaxThreads];
};

// Sees each convolution and linear layer of a fast-backend run after it ran (m2d-convert quantize
// measures the layers' inputs and outputs with it): the layer (nets/layers.h), n, its input, the
// residual added (or null) and its output. Runs with one thread only (RunOptions::observer).
struct Conv2dLayer;
struct LinearLayer;
struct LayerObserver {
  virtual ~LayerObserver() = default;
  virtual void conv2d(const Conv2dLayer& layer, int n, const float* src, const float* residual, const float* dst) = 0;
  virtual void linear(const LinearLayer& layer, int n, const float* src, const float* residual, const float* dst) = 0;
};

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
  // Inside exec_team's region: every thread of the team runs the caller's code, and exec_parallel
  // runs its body on the calling thread, then a barrier, instead of opening a region of its own.
  bool in_team = false;
  TeamClaims* team_claims = nullptr;    // exec_team's counters, shared by the team
  TeamBarrier* team_barrier = nullptr;  // exec_team's barrier between calls (null: omp barrier)
  LayerObserver* observer = nullptr;    // RunOptions::observer
};

// The barrier after a call inside exec_team's region.
inline void team_barrier_wait(const ExecContext& ctx) {
  if (ctx.team_barrier) {
    ctx.team_barrier->wait();
    return;
  }
#if defined(_OPENMP)
#pragma omp barrier
#endif
}

// Runs body(split, scratch) on every thread of one parallel region (no region for 1 thread).
// Every layer is one region: the region's end is the barrier between layers (inside exec_team the
// team's region is reused and a barrier follows body).
template <class Body>
void exec_parallel(const ExecContext& ctx, Body&& body) {
#if defined(_OPENMP)
  if (ctx.in_team) {  // threads = the team's size (exec_team)
    const int t = omp_get_thread_num();
    body(ThreadSplit{t, ctx.threads}, ctx.scratch + ctx.scratch_stride * size_t(t));
    team_barrier_wait(ctx);
    return;
  }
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

// exec_parallel for a kernel that balances its items between the threads (kernels/work_claims.h):
// body's ThreadSplit carries this call's claim counters. One kernel call per body (the counters
// are the call's), and, like exec_parallel, the same calls on every thread of a team.
template <class Body>
void exec_parallel_balanced(const ExecContext& ctx, Body&& body) {
#if defined(_OPENMP)
  if (ctx.threads > 1 && ctx.threads <= WorkClaims::kMaxThreads) {
    if (ctx.in_team && ctx.team_claims) {
      const int t = omp_get_thread_num();
      TeamClaims& tc = *ctx.team_claims;
      const int64_t call = tc.calls[t].count++;
      tc.slot[(call + 1) % 2].reset(t);
      body(ThreadSplit{t, ctx.threads, &tc.slot[call % 2]}, ctx.scratch + ctx.scratch_stride * size_t(t));
      team_barrier_wait(ctx);
      return;
    }
    if (!ctx.in_team) {
      WorkClaims claims;  // all zero; the region's end is the call's barrier
#pragma omp parallel num_threads(ctx.threads)
      {
        const int t = omp_get_thread_num();
        body(ThreadSplit{t, omp_get_num_threads(), &claims}, ctx.scratch + ctx.scratch_stride * size_t(t));
      }
      return;
    }
  }
#endif
  exec_parallel(ctx, std::forward<Body>(body));
}

// Whether a fast-backend run should open exec_team's region at this level: more than one thread,
// not inside a team already, and fp32 layers only (16-bit weights widen with a scratch check that
// may throw, and oneDNN opens a region per layer).
inline bool opens_team(const ExecContext* ctx) {
  return ctx && ctx->threads > 1 && !ctx->in_team && !ctx->dnnl && !ctx->weights;
}

// Sizes the team region's barrier, once per region, from inside it (every thread calls this; one
// sets it, and omp single's own barrier publishes it): no spin with more threads than CPUs.
inline void team_barrier_setup(TeamBarrier& barrier) {
#if defined(_OPENMP)
#pragma omp single
  barrier.set_threads(omp_get_num_threads(), omp_get_num_threads() <= omp_get_num_procs());
#else
  barrier.set_threads(1);
#endif
}

// Runs body(team) on every thread of one region of up to ctx.threads threads, team.in_team set:
// the layers body runs then share the region, a barrier between layers instead of a region each
// (here a fork/join costs ~2.8 us, an omp barrier ~1.3 us, the team's TeamBarrier ~0.4 us; the
// encoder has ~55 layers per phrase).
// body must run the same exec_parallel calls on every thread, must not throw (an exception may
// not leave a region), and must not run anything with side effects outside exec_parallel.
template <class Body>
void exec_team(const ExecContext& ctx, Body&& body) {
#if defined(_OPENMP)
  if (ctx.threads > 1 && !ctx.in_team) {
    TeamClaims claims;    // shared by the team (declared outside the region)
    TeamBarrier barrier;  // sized once the region knows its team
#pragma omp parallel num_threads(ctx.threads)
    {
      team_barrier_setup(barrier);
      ExecContext team = ctx;
      team.in_team = true;
      team.team_claims = &claims;
      team.team_barrier = &barrier;
      team.threads = omp_get_num_threads();  // fewer than asked when nested or limited
      body(team);
    }
    return;
  }
#endif
  body(ctx);
}

}  // namespace m2d

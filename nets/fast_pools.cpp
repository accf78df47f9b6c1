// The fast backend of the pools and means: the SIMD twins (kernels/maxpool2d/maxpool2d_fast.h,
// kernels/mean/mean_fast.h) on each thread's share of the planes (rows); the means are tiny
// (E's 512 x 4 x 4 per phrase), so they run on one thread without a parallel region.
#include <algorithm>
#include <vector>

#include "kernels/maxpool2d/maxpool2d_fast.h"
#include "kernels/mean/mean_fast.h"
#include "nets/layers.h"

namespace m2d {

// ---- pools ----

void Maxpool2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  Maxpool2dShape s = shape;
  s.n = n;
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) { maxpool2d_f32(ctx.isa, s, Maxpool2dArgs{src, dst}, t); });
}

// Rows this short or fewer run on the calling thread: a parallel region costs more (m2d-bench
// mean/E.width_mean/bs8: 0.02 ms on one thread, docs/decisions/002-conv-engine.md).
constexpr int64_t kMeanSerialFloats = int64_t(1) << 18;

void MeanLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  const MeanShape s{int64_t(n) * rows_per_sample, len};
  if (s.rows * s.len <= kMeanSerialFloats) return mean_f32_lastaxis(ctx.isa, s, MeanArgs{src, dst}, ThreadSplit{});
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) { mean_f32_lastaxis(ctx.isa, s, MeanArgs{src, dst}, t); });
}

}  // namespace m2d

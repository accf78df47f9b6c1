// The fast backend of the pools and means: for now the reference kernel on each thread's share
// of the planes (rows).
#include <algorithm>
#include <vector>

#include "nets/layers.h"

namespace m2d {

// ---- pools: the reference kernel on each thread's share of the planes (rows) ----

void Maxpool2dLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  const int64_t planes = int64_t(n) * shape.c;
  const int64_t in_plane = int64_t(shape.h) * shape.w, out_plane = int64_t(shape.out_h()) * shape.out_w();
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) {
    const IndexRange r = split_range(planes, t);
    if (r.size() <= 0) return;
    Maxpool2dShape s = shape;
    s.n = 1;
    s.c = int(r.size());
    fn(s, Maxpool2dArgs{src + r.begin * in_plane, dst + r.begin * out_plane});
  });
}

void MeanLayer::run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const {
  const int64_t rows = int64_t(n) * rows_per_sample;
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) {
    const IndexRange r = split_range(rows, t);
    if (r.size() > 0) fn(MeanShape{r.size(), len}, MeanArgs{src + r.begin * len, dst + r.begin});
  });
}

}  // namespace m2d

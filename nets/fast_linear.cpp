// The fast backend of LinearLayer: weights packed once at load as 32-column panels
// (kernels/linear/linear_pack.h), split across the context's threads.
#include <algorithm>
#include <vector>

#include "kernels/linear/linear_pack.h"
#include "nets/layers.h"

namespace m2d {
namespace {

const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

}  // namespace

// ---- linear ----

void LinearLayer::pack_fast() {
  packed.assign(linear_packed_floats(shape.in, shape.out), 0.f);
  linear_pack_out_in(shape.in, shape.out, weights.data(), packed.data());
}

void LinearLayer::run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const {
  const LinearShape s{n, shape.in, shape.out};
  const LinearArgs a{src, packed.data(), or_null(bias), residual, dst, act};
  exec_parallel(ctx, [&](const ThreadSplit& t, float*) { linear_f32_panels(ctx.isa, s, a, t); });
}

}  // namespace m2d

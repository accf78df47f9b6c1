// The fp32 optimizer loops of optimizer_update.h compiled with AVX-512 flags (16 lanes, vsqrtps,
// vdivps). Bit-identical to the portable build: the same IEEE operations in the same order per
// element, no FMA contraction across the update (each element is independent).
#include "train/optimizer_kernels.h"
#include "train/optimizer_update.h"

namespace m2d {
namespace train {

void adam_update_f32_avx512(long begin, long end, float* w, const float* g, float* m, float* v, float b1, float b2,
                            float step_size, float inv_sqrt_bc2, float eps, float wd) {
  adam_update<float>(begin, end, w, g, m, v, b1, b2, step_size, inv_sqrt_bc2, eps, wd);
}

void sgd_update_f32_avx512(long begin, long end, float* w, const float* g, float* buf, float mu, float lr, float wd,
                           bool first) {
  sgd_update<float>(begin, end, w, g, buf, mu, lr, wd, first);
}

}  // namespace train
}  // namespace m2d

// Internal: ISA-specific optimizer loops (train/optimizer_avx512.cpp), called by optimizer.cpp.
#pragma once

namespace m2d {
namespace train {

void adam_update_f32_avx512(long begin, long end, float* w, const float* g, float* m, float* v, float b1, float b2,
                            float step_size, float inv_sqrt_bc2, float eps, float wd);
void sgd_update_f32_avx512(long begin, long end, float* w, const float* g, float* buf, float mu, float lr, float wd,
                           bool first);

}  // namespace train
}  // namespace m2d

// mean reference: Σ left to right in fp32, divided by len.
#include "kernels/mean/mean.h"

namespace m2d {

void mean_f32_lastaxis_ref(const MeanShape& s, const MeanArgs& a) {
  for (int64_t r = 0; r < s.rows; ++r) {
    const float* x = a.src + r * s.len;
    float acc = 0.f;
    for (int64_t i = 0; i < s.len; ++i) acc += x[i];
    a.dst[r] = acc / float(s.len);
  }
}

}  // namespace m2d

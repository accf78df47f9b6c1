// maxpool2d 3x3 / 2 / pad 1, AVX-512 (maxpool2d_fast.h): per output row the shared row kernel
// (maxpool_row_avx512.h). Checked against maxpool2d_f32_nchw_ref (tests/kernels/test_small_kernels.cpp).
#include "kernels/maxpool2d/maxpool2d_fast.h"
#include "kernels/maxpool2d/maxpool_row_avx512.h"

namespace m2d {

void maxpool2d_f32_3x3s2_avx512(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t) {
  const int oh = s.out_h(), ow = s.out_w();
  const IndexRange planes = split_range(int64_t(s.n) * s.c, t);
  for (int64_t p = planes.begin; p < planes.end; ++p) {
    const float* src = a.src + p * s.h * s.w;
    float* dst = a.dst + p * oh * ow;
    for (int oy = 0; oy < oh; ++oy) {
      const int y0 = 2 * oy - 1 < 0 ? 0 : 2 * oy - 1, y1 = 2 * oy + 1 < s.h ? 2 * oy + 1 : s.h - 1;
      const float* rows[3];
      for (int y = y0; y <= y1; ++y) rows[y - y0] = src + int64_t(y) * s.w;
      avx512_pool::maxpool_row_3x3s2(rows, y1 - y0 + 1, s.w, ow, dst + int64_t(oy) * ow);
    }
  }
}

}  // namespace m2d

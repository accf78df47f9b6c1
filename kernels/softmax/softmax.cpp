// softmax dispatch and the reference on a thread's share of the rows (softmax.h).
#include "kernels/softmax/softmax.h"

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void softmax_f32_rows_ref(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t) {
  const IndexRange r = split_range(rows, t);
  if (r.size() > 0) softmax_f32_ref(r.size(), cols, src + r.begin * cols, dst + r.begin * cols);
}

void softmax_f32(Isa isa, int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return softmax_f32_avx512(rows, cols, src, dst, t);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return softmax_f32_avx2(rows, cols, src, dst, t);
#endif
  softmax_f32_rows_ref(rows, cols, src, dst, t);
}

}  // namespace m2d

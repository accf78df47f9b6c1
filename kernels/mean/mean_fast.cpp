// mean dispatch and the reference on a thread's share of the rows (mean_fast.h).
#include "kernels/mean/mean_fast.h"

namespace m2d {

void mean_f32_lastaxis_rows_ref(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t) {
  const IndexRange r = split_range(s.rows, t);
  if (r.size() > 0) mean_f32_lastaxis_ref(MeanShape{r.size(), s.len}, MeanArgs{a.src + r.begin * s.len, a.dst + r.begin});
}

void mean_f32_lastaxis(Isa isa, const MeanShape& s, const MeanArgs& a, const ThreadSplit& t) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512 && s.len * 16 < (int64_t(1) << 31)) return mean_f32_lastaxis_avx512(s, a, t);
#endif
#if M2D_HAS_AVX2
  if ((isa == Isa::avx2 || isa == Isa::avx512) && s.len * 8 < (int64_t(1) << 31)) return mean_f32_lastaxis_avx2(s, a, t);
#endif
  mean_f32_lastaxis_rows_ref(s, a, t);
}

}  // namespace m2d

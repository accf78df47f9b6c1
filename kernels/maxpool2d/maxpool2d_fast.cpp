// maxpool2d dispatch and the reference on a thread's share of the planes (maxpool2d_fast.h).
#include "kernels/maxpool2d/maxpool2d_fast.h"

namespace m2d {

bool maxpool2d_fast_applies(const Maxpool2dShape& s) {
  return s.k == 3 && s.stride == 2 && s.pad == 1 && s.h >= 1 && s.w >= 1;
}

void maxpool2d_f32_planes_ref(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t) {
  const IndexRange r = split_range(int64_t(s.n) * s.c, t);
  if (r.size() <= 0) return;
  const int64_t in_plane = int64_t(s.h) * s.w, out_plane = int64_t(s.out_h()) * s.out_w();
  Maxpool2dShape part = s;
  part.n = 1;
  part.c = int(r.size());
  maxpool2d_f32_nchw_ref(part, Maxpool2dArgs{a.src + r.begin * in_plane, a.dst + r.begin * out_plane});
}

void maxpool2d_f32(Isa isa, const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t) {
  if (maxpool2d_fast_applies(s)) {
#if M2D_HAS_AVX512
    if (isa == Isa::avx512) return maxpool2d_f32_3x3s2_avx512(s, a, t);
#endif
#if M2D_HAS_AVX2
    if (isa == Isa::avx2 || isa == Isa::avx512) return maxpool2d_f32_3x3s2_avx2(s, a, t);
#endif
  }
  maxpool2d_f32_planes_ref(s, a, t);
}

}  // namespace m2d

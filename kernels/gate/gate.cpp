// Gate dispatch and the reference on a thread's share (gate.h).
#include "kernels/gate/gate.h"

#include "kernels/eltwise/eltwise.h"

namespace m2d {

void gate_f32_share_ref(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                        const ThreadSplit& t) {
  const IndexRange r = split_range(count, t);
  if (r.size() > 0)
    gate_f32_ref(r.size(), shortcut ? shortcut + r.begin : nullptr, h + r.begin, gate + r.begin, dst + r.begin);
}

void gate_f32(Isa isa, int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
              const ThreadSplit& t) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return gate_f32_avx512(count, shortcut, h, gate, dst, t);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return gate_f32_avx2(count, shortcut, h, gate, dst, t);
#endif
  gate_f32_share_ref(count, shortcut, h, gate, dst, t);
}

}  // namespace m2d

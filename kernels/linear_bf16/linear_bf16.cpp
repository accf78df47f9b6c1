// bf16 linear: packing and dispatch (linear_bf16.h).
#include "kernels/linear_bf16/linear_bf16.h"

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/linear/linear_pack.h"

namespace m2d {

size_t linear_bf16_packed_elems(int in, int out) {
  return size_t((out + kLinearNr - 1) / kLinearNr) * size_t(gemm_bf16_pairs(in)) * kLinearNr * 2;
}

void linear_bf16_pack_out_in(int in, int out, const float* w, uint16_t* packed) {
  const int panels = (out + kLinearNr - 1) / kLinearNr;
  const int64_t pairs = gemm_bf16_pairs(in);
  for (int p = 0; p < panels; ++p)
    for (int64_t j = 0; j < pairs; ++j)
      for (int c = 0; c < kLinearNr; ++c)
        for (int e = 0; e < 2; ++e) {
          const int o = p * kLinearNr + c;
          const int64_t i = 2 * j + e;
          packed[((int64_t(p) * pairs + j) * kLinearNr + c) * 2 + e] =
              o < out && i < in ? bf16_round(w[int64_t(o) * in + i]) : uint16_t(0);
        }
}

size_t linear_bf16_scratch_floats(int in) { return size_t(kLinearMr) * size_t(gemm_bf16_pairs(in)) + 16; }

void linear_bf16_panels(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512BF16
  if (cpu_has(CpuExt::avx512_bf16)) return linear_bf16_panels_avx512bf16(s, a, t, scratch);
#endif
  linear_bf16_panels_scalar(s, a, t, scratch);
}

}  // namespace m2d

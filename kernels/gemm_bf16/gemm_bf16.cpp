// bf16 GEMM engine: weight packing, scratch sizes and the dispatch (gemm_bf16.h).
#include "kernels/gemm_bf16/gemm_bf16.h"

#include <algorithm>

namespace m2d {

size_t gemm_bf16_packed_elems(int c_out, int64_t k) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * size_t(gemm_bf16_pairs(k)) * kGemmMr * 2;
}

void gemm_bf16_pack_oihw(int c_out, int64_t k, const float* oihw, uint16_t* packed) {
  const int blocks = (c_out + kGemmMr - 1) / kGemmMr;
  const int64_t pairs = gemm_bf16_pairs(k);
  for (int b = 0; b < blocks; ++b)
    for (int64_t p = 0; p < pairs; ++p)
      for (int r = 0; r < kGemmMr; ++r)
        for (int j = 0; j < 2; ++j) {
          const int oc = b * kGemmMr + r;
          const int64_t kk = 2 * p + j;
          packed[((int64_t(b) * pairs + p) * kGemmMr + r) * 2 + j] =
              oc < c_out && kk < k ? bf16_round(oihw[int64_t(oc) * k + kk]) : uint16_t(0);
        }
}

size_t gemm_bf16_scratch_floats(const GemmConvGeom& g) {
  // The fp32 engine's (B chunk + tile) and the bf16 copy of the B chunk (half its floats).
  const size_t kc = size_t(std::min<int64_t>(std::max<int64_t>(g.k(), 1), kGemmKc));
  return gemm_scratch_floats(g) + (kc + 1) / 2 * kGemmNr + 16;
}

bool gemm_bf16_fast_available() {
#if M2D_HAS_AVX512BF16
  return cpu_has(CpuExt::avx512_bf16);
#else
  return false;
#endif
}

void gemm_conv_bf16(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512BF16
  if (cpu_has(CpuExt::avx512_bf16)) return gemm_conv_bf16_avx512bf16(g, a, t, scratch);
#endif
  gemm_conv_bf16_scalar(g, a, t, scratch);
}

}  // namespace m2d

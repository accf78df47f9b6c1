// bf16 GEMM engine: weight packing, scratch sizes and the dispatch (gemm_bf16.h).
#include "kernels/gemm_bf16/gemm_bf16.h"

#include <algorithm>
#include <vector>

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

namespace {
int winograd_xis(WinogradTile tile) { return tile == WinogradTile::f4x4 ? 36 : 16; }
}  // namespace

size_t winograd_bf16_packed_elems(WinogradTile tile, int c_out, int c_in) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * size_t(winograd_xis(tile)) * size_t(gemm_bf16_pairs(c_in)) *
         kGemmMr * 2;
}

void winograd_bf16_pack_oihw(WinogradTile tile, int c_out, int c_in, const float* oihw, uint16_t* packed) {
  std::vector<float> u(winograd_packed_floats(tile, c_out, c_in), 0.f);  // [blocks][xis][c_in][8]
  winograd_pack_oihw(tile, c_out, c_in, oihw, u.data());
  const int64_t blocks = (c_out + kGemmMr - 1) / kGemmMr, xis = winograd_xis(tile), pairs = gemm_bf16_pairs(c_in);
  for (int64_t bx = 0; bx < blocks * xis; ++bx)
    for (int64_t p = 0; p < pairs; ++p)
      for (int r = 0; r < kGemmMr; ++r)
        for (int e = 0; e < 2; ++e) {
          const int64_t ic = 2 * p + e;
          packed[((bx * pairs + p) * kGemmMr + r) * 2 + e] = ic < c_in ? bf16_round(u[(bx * c_in + ic) * kGemmMr + r]) : 0;
        }
}

size_t winograd_bf16_scratch_floats(WinogradTile tile, const Conv2dShape& s) {
  // The fp32 engine's (V and the M tiles, rounded up to a cache line), then V in bf16 pairs.
  return (winograd_scratch_floats(tile, s) + 15) / 16 * 16 +
         size_t(winograd_xis(tile)) * size_t(gemm_bf16_pairs(s.c_in)) * kGemmNr + 16;
}

void conv2d_bf16_winograd(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a, const ThreadSplit& t,
                          float* scratch) {
#if M2D_HAS_AVX512BF16
  if (cpu_has(CpuExt::avx512_bf16)) return conv2d_bf16_winograd_avx512bf16(tile, s, a, t, scratch);
#endif
  conv2d_bf16_winograd_scalar(tile, s, a, t, scratch);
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

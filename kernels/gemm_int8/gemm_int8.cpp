// int8 GEMM engine and linear panels: weight quantisation, packing, scratch sizes and the
// dispatch (gemm_int8.h).
#include "kernels/gemm_int8/gemm_int8.h"

#include <algorithm>

#include "kernels/linear/linear_pack.h"

namespace m2d {

void int8_quantize_rows(int rows, int64_t k, const float* w, int8_t* w8, float* scale) {
  for (int r = 0; r < rows; ++r) {
    const float* row = w + int64_t(r) * k;
    float amax = 0.f;
    for (int64_t i = 0; i < k; ++i) amax = std::max(amax, std::fabs(row[i]));
    const float s = amax > 0.f ? amax / float(kInt8WeightMax) : 1.f;
    scale[r] = s;
    for (int64_t i = 0; i < k; ++i) {
      const float q = std::nearbyint(row[i] / s);
      w8[int64_t(r) * k + i] = int8_t(std::clamp(q, -float(kInt8WeightMax), float(kInt8WeightMax)));
    }
  }
}

size_t gemm_int8_packed_bytes(int c_out, int64_t k) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * size_t(gemm_int8_quads(k)) * kGemmMr * kInt8Quad;
}

namespace {

// w8 [rows][k] -> [ceil(rows/width)][ceil(k/4)][width][4] (zeros past rows and k); w_sum per row.
void pack_quads(int rows, int64_t k, int width, const int8_t* w8, int8_t* packed, int32_t* w_sum) {
  const int blocks = (rows + width - 1) / width;
  const int64_t quads = gemm_int8_quads(k);
  for (int r = 0; r < rows; ++r) {
    int32_t sum = 0;
    for (int64_t i = 0; i < k; ++i) sum += w8[int64_t(r) * k + i];
    w_sum[r] = sum;
  }
  for (int b = 0; b < blocks; ++b)
    for (int64_t q = 0; q < quads; ++q)
      for (int c = 0; c < width; ++c)
        for (int j = 0; j < kInt8Quad; ++j) {
          const int r = b * width + c;
          const int64_t i = q * kInt8Quad + j;
          packed[((int64_t(b) * quads + q) * width + c) * kInt8Quad + j] = r < rows && i < k ? w8[int64_t(r) * k + i] : int8_t(0);
        }
}

}  // namespace

void gemm_int8_pack(int c_out, int64_t k, const int8_t* w8, int8_t* packed, int32_t* w_sum) {
  pack_quads(c_out, k, kGemmMr, w8, packed, w_sum);
}

size_t gemm_int8_scratch_floats(const GemmConvGeom& g) {
  // The fp32 engine's (B chunk + tile) and the u8 copy of the B chunk (a quarter of its floats).
  const size_t kc = size_t(std::min<int64_t>(std::max<int64_t>(g.k(), 1), kGemmKc));
  return gemm_scratch_floats(g) + (kc + kInt8Quad - 1) / kInt8Quad * kGemmNr + 16;
}

bool gemm_int8_fast_available() {
#if M2D_HAS_AVX512VNNI
  return cpu_has(CpuExt::avx512_vnni);
#else
  return false;
#endif
}

void gemm_conv_int8(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512VNNI
  if (cpu_has(CpuExt::avx512_vnni)) return gemm_conv_int8_avx512vnni(g, a, t, scratch);
#endif
  gemm_conv_int8_scalar(g, a, t, scratch);
}

size_t linear_int8_packed_bytes(int in, int out) {
  return size_t((out + kLinearNr - 1) / kLinearNr) * size_t(gemm_int8_quads(in)) * kLinearNr * kInt8Quad;
}

void linear_int8_pack(int in, int out, const int8_t* w8, int8_t* packed, int32_t* w_sum) {
  pack_quads(out, in, kLinearNr, w8, packed, w_sum);
}

size_t linear_int8_scratch_floats(int in) { return size_t(kLinearMr) * size_t(gemm_int8_quads(in)) + 16; }

void linear_int8_panels(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512VNNI
  if (cpu_has(CpuExt::avx512_vnni)) return linear_int8_panels_avx512vnni(s, a, t, scratch);
#endif
  linear_int8_panels_scalar(s, a, t, scratch);
}

}  // namespace m2d

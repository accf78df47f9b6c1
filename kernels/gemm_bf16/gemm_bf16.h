// The bf16 implicit-GEMM convolution engine (docs/precision.md): the fp32 engine's geometry
// (kernels/conv2d/conv2d_pack.h, GemmConvGeom), its im2col and its fused epilogue (bias, residual,
// activation in fp32), with the multiply-adds in bf16:
//   dst = act(sum_k bf16(A[oc][k]) * bf16(B[k][col]) + bias[oc] + residual)
// A (weights) is rounded to bf16 once at load, B (the layer's input, im2col'd) at each call; both
// round to nearest even with denormals flushed to zero, as vcvtne2ps2bf16 does. The sum is fp32:
// per pair of k (2j, 2j+1), acc += a[2j] * b[2j], then acc += a[2j+1] * b[2j+1], each product exact
// (8-bit mantissas) and each add rounded to fp32, as vdpbf16ps computes it (odd K: a zero pair).
// Linear layers run on the same engine as 1x1 convolutions on 1x1 planes (n images of `in`
// channels are exactly [n][in]).
//
// Packed weights: [ceil(c_out/8)][ceil(K/2)][8][2] bf16 (uint16): row block, pair of k, output
// channel, k within the pair (zero rows past c_out, a zero k past an odd K).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/cpu_features.h"

namespace m2d {

// Round to nearest even, denormals to signed zero, NaN stays a quiet NaN (vcvtne2ps2bf16).
inline uint16_t bf16_round(float x) {
  uint32_t u;
  std::memcpy(&u, &x, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40u);
  if ((u & 0x7f800000u) == 0) return uint16_t((u >> 16) & 0x8000u);  // zero or denormal
  return uint16_t((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}
// Exact; denormal bf16 (never produced by bf16_round) read as zero, as vdpbf16ps does.
inline float bf16_value(uint16_t h) {
  const uint32_t u = (h & 0x7f80u) == 0 ? uint32_t(h & 0x8000u) << 16 : uint32_t(h) << 16;
  float x;
  std::memcpy(&x, &u, 4);
  return x;
}

// vdpbf16ps flushes a denormal result to zero (the scalar twins' adds).
inline float bf16_ftz(float x) {
  uint32_t u;
  std::memcpy(&u, &x, 4);
  if ((u & 0x7f800000u) != 0) return x;
  u &= 0x80000000u;
  std::memcpy(&x, &u, 4);
  return x;
}

inline int64_t gemm_bf16_pairs(int64_t k) { return (k + 1) / 2; }
size_t gemm_bf16_packed_elems(int c_out, int64_t k);  // uint16 elements
// From fp32 OIHW weights [c_out][K] (K = c_in * kh * kw, or a linear layer's [out][in]).
void gemm_bf16_pack_oihw(int c_out, int64_t k, const float* oihw, uint16_t* packed);
// Per-thread scratch in floats (64-byte aligned by the caller), any split of g.
size_t gemm_bf16_scratch_floats(const GemmConvGeom& g);

struct GemmBf16Args {
  const float* src;         // [n][c_in][h][w] fp32, rounded to bf16 as it is packed
  const uint16_t* packed;   // gemm_bf16_pack_oihw
  const float* bias;        // [c_out] or null
  const float* residual;    // dst-shaped or null
  float* dst;
  Activation act;
};

// Plain loops with the same rounding and summation order: the engine's yardstick. The split
// is gemm_share's (static), so it ignores claims.
void gemm_conv_bf16_scalar(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float* scratch);
// AVX-512 BF16 (only call where cpu_has(CpuExt::avx512_bf16)); items balanced as the fp32 engine's.
void gemm_conv_bf16_avx512bf16(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float* scratch);
// The AVX-512 BF16 engine where this CPU has it, else the scalar twin (slow, but the same numbers).
void gemm_conv_bf16(const GemmConvGeom& g, const GemmBf16Args& a, const ThreadSplit& t, float* scratch);
bool gemm_bf16_fast_available();  // cpu_has(avx512_bf16) and the build compiled the engine

// The fp32 engine's AVX-512 pieces the bf16 engine reuses (kernels/conv2d/conv2d_avx512.cpp):
// im2col of rows [k0, k1) of one panel into bbuf [k1-k0][32], and the epilogue of row blocks
// [block0, block1) from the fp32 tile cpanel [block][8][32].
void gemm_pack_b_f32_avx512(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg,
                            bool dense_1x1, int64_t k0, int64_t k1, float* bbuf);
void gemm_epilogue_f32_avx512(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
                              int64_t block0, int64_t block1, const float* cpanel);

}  // namespace m2d

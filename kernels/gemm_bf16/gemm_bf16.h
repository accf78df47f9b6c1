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

// ---- Winograd in bf16: the fp32 Winograd engines (kernels/winograd/winograd.h) with V (the
// transformed input) rounded to bf16 pairs along c_in and U (the transformed weights) packed as
// bf16 pairs [ceil(c_out/8)][xis][ceil(c_in/2)][8][2], the alpha^2 GEMMs in vdpbf16ps order; the
// transforms, bias, residual and activation stay fp32.
// The tile a bf16 layer takes: F(2x2, 3x3) wherever Winograd applies. F(4x4)'s transforms
// amplify V's rounding: 2.8e-2 of the output's scale against fp32, F(2x2) 3e-3 like the GEMM
// engine (tests/kernels/test_gemm_bf16.cpp); with bf16's 2x, F(2x2) still does 4.5x fewer
// multiply instructions than the direct fp32 convolution.
inline WinogradTile winograd_bf16_tile_for(const Conv2dShape& s) {
  return winograd_applies(s, nullptr) ? WinogradTile::f2x2 : WinogradTile::none;
}
size_t winograd_bf16_packed_elems(WinogradTile tile, int c_out, int c_in);
void winograd_bf16_pack_oihw(WinogradTile tile, int c_out, int c_in, const float* oihw, uint16_t* packed);
size_t winograd_bf16_scratch_floats(WinogradTile tile, const Conv2dShape& s);  // per thread
// Plain loops, the same rounding and dot-product order (kernels/winograd/winograd.cpp).
void conv2d_bf16_winograd_scalar(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a, const ThreadSplit& t,
                                 float* scratch);
// AVX-512 with the AVX-512 BF16 GEMMs (kernels/winograd/winograd_avx512.cpp); only where
// gemm_bf16_fast_available().
void conv2d_bf16_winograd_avx512bf16(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a,
                                     const ThreadSplit& t, float* scratch);
// The AVX-512 BF16 engine where this CPU has it, else the scalar twin.
void conv2d_bf16_winograd(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a, const ThreadSplit& t,
                          float* scratch);
// The bf16 pieces the Winograd engine calls (gemm_bf16_avx512bf16.cpp): b [k][32] fp32 -> bh
// [ceil(k/2)][32][2]; c [8][32] = a [pairs][8][2] x b [pairs][32][2]; two row blocks (c0, c1) and
// one row block x 16 lanes for narrow panels.
void gemm_bf16_round_b_pairs(const float* b, int64_t k, uint16_t* bh);
void gemm_bf16_micro_8x32(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c);
void gemm_bf16_micro_16x16(int64_t pairs, const uint16_t* a0, const uint16_t* a1, const uint16_t* b, float* c0, float* c1);
void gemm_bf16_micro_8x16(int64_t pairs, const uint16_t* a, const uint16_t* b, float* c);

// The fp32 engine's AVX-512 pieces the bf16 engine reuses (kernels/conv2d/conv2d_avx512.cpp):
// im2col of rows [k0, k1) of one panel into bbuf [k1-k0][32], and the epilogue of row blocks
// [block0, block1) from the fp32 tile cpanel [block][8][32].
void gemm_pack_b_f32_avx512(const GemmConvGeom& g, const float* src, const GemmSegment* segs, int nseg,
                            bool dense_1x1, int64_t k0, int64_t k1, float* bbuf);
void gemm_epilogue_f32_avx512(const GemmConvGeom& g, const GemmConvArgs& a, const GemmSegment* segs, int nseg,
                              int64_t block0, int64_t block1, const float* cpanel);
// Whether each 16-lane half of a full panel lands on 16 consecutive dst elements (then the tile
// can be stored from registers); at[h] = dst index of lane 16 h, channel 0.
bool gemm_halves_contiguous_avx512(const GemmConvGeom& g, const GemmSegment* segs, int nseg, int64_t at[2]);

}  // namespace m2d

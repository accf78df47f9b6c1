// The int8 implicit-GEMM convolution engine and int8 linear panels (docs/precision.md): the fp32
// engine's geometry (kernels/conv2d/conv2d_pack.h, GemmConvGeom), its im2col and its fused
// epilogue, with the multiply-adds u8 x s8 -> s32 (vpdpbusd, AVX-512 VNNI):
//   q[k][col] = u8 (x[k][col] quantised: clamp(round(x / src_scale), -zp, 255 - zp) + zp)
//   acc       = sum_k w8[oc][k] * q[k][col] - zp * sum_k w8[oc][k]        (exact, s32)
//   dst       = act(float(acc) * dequant[oc] + bias[oc] + residual)       (fp32, in this order)
// where w8 are the symmetric per-output-channel s8 weights (w ~ w8 * w_scale[oc]), dequant[oc] =
// src_scale * w_scale[oc], and zp (the zero point) is 0 for a layer whose input is >= 0 (after
// ReLU: u8 covers [0, 255 * src_scale]) or 128 for one whose input can be negative. The im2col
// padding is x = 0, which quantises to zp and so adds nothing after the compensation term. The
// integer sums are exact (|acc| <= K * 255 * 127 < 2^31 for K <= 66000), so the scalar twins
// equal the VNNI kernels bit for bit (sigmoid aside: its vector exp is a few ulps from std::exp).
//
// Packed weights: conv [ceil(c_out/8)][ceil(K/4)][8][4] s8 (row block, quad of k, output channel,
// k within the quad; zero rows past c_out, zero k past K); linear [ceil(out/32)][ceil(in/4)][32][4].
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/cpu_features.h"
#include "kernels/linear/linear.h"

namespace m2d {

constexpr int kInt8Quad = 4;          // k per vpdpbusd lane
constexpr int kInt8WeightMax = 127;   // symmetric: -127..127 (no -128, so |w8| is a valid s8)
constexpr int kInt8SignedZeroPoint = 128;  // the zero point of an input that can be negative

inline int64_t gemm_int8_quads(int64_t k) { return (k + kInt8Quad - 1) / kInt8Quad; }

// x -> u8 as the kernels quantise a layer's input (NaN -> 0, the low clamp; rounding to nearest
// even, as vcvtps2dq in the default MXCSR mode).
inline uint8_t int8_quantize_u8(float x, float inv_scale, int zero_point) {
  float t = x * inv_scale;
  const float lo = float(-zero_point), hi = float(255 - zero_point);
  if (!(t >= lo)) t = lo;
  if (t > hi) t = hi;
  return uint8_t(int(std::nearbyint(t)) + zero_point);
}

// Symmetric per-row quantisation of fp32 weights [rows][k] (a conv's OIHW, a linear's [out][in]):
// scale[r] = max|w[r]| / 127 (1 for an all-zero row), w8 = clamp(round(w / scale), -127, 127).
void int8_quantize_rows(int rows, int64_t k, const float* w, int8_t* w8, float* scale);

size_t gemm_int8_packed_bytes(int c_out, int64_t k);
// From s8 weights [c_out][K]; w_sum[oc] = sum_k w8[oc][k] (the compensation term's factor).
void gemm_int8_pack(int c_out, int64_t k, const int8_t* w8, int8_t* packed, int32_t* w_sum);
// Per-thread scratch in floats (64-byte aligned by the caller), any split of g.
size_t gemm_int8_scratch_floats(const GemmConvGeom& g);

struct GemmInt8Args {
  const float* src;        // [n][c_in][h][w] fp32, quantised to u8 as it is packed
  float src_inv_scale;     // 1 / src_scale
  int src_zero_point;      // 0 (input >= 0) or kInt8SignedZeroPoint
  const int8_t* packed;    // gemm_int8_pack
  const int32_t* w_sum;    // [c_out], gemm_int8_pack
  const float* dequant;    // [c_out]: src_scale * w_scale[oc]
  const float* bias;       // [c_out] or null
  const float* residual;   // dst-shaped or null
  float* dst;
  Activation act;
};

// Plain loops with the same integer sums and epilogue: the engine's yardstick (gemm_share's
// static split; it ignores claims).
void gemm_conv_int8_scalar(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float* scratch);
// AVX-512 VNNI (only call where cpu_has(CpuExt::avx512_vnni)); items balanced as the fp32 engine's.
void gemm_conv_int8_avx512vnni(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float* scratch);
// The AVX-512 VNNI engine where this CPU has it, else the scalar twin (slow, the same numbers).
void gemm_conv_int8(const GemmConvGeom& g, const GemmInt8Args& a, const ThreadSplit& t, float* scratch);
bool gemm_int8_fast_available();  // cpu_has(avx512_vnni) and the build compiled the engine

// ---- linear layers (P): dst[n][out] = act(float(sum_i w8[o][i] * q(src[r][i]) - zp * w_sum[o])
// * dequant[o] + bias[o] + residual). Weights as column panels [ceil(out/32)][ceil(in/4)][32][4]
// s8; src rows quantised to u8 quads in the per-thread scratch, 8 rows at a time.
size_t linear_int8_packed_bytes(int in, int out);
void linear_int8_pack(int in, int out, const int8_t* w8, int8_t* packed, int32_t* w_sum);  // w8 [out][in]
size_t linear_int8_scratch_floats(int in);  // per thread

struct LinearInt8Args {
  const float* src;        // [n][in]
  float src_inv_scale;
  int src_zero_point;
  const int8_t* packed;    // linear_int8_pack
  const int32_t* w_sum;    // [out]
  const float* dequant;    // [out]
  const float* bias;       // [out] or null
  const float* residual;   // [n][out] or null
  float* dst;              // [n][out]; must not alias src
  Activation act;
};

void linear_int8_panels_scalar(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float* scratch);
void linear_int8_panels_avx512vnni(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float* scratch);
void linear_int8_panels(const LinearShape& s, const LinearInt8Args& a, const ThreadSplit& t, float* scratch);

}  // namespace m2d

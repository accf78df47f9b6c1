// Widening 16-bit weights to fp32, panel by panel (nets/: a model loaded from an fp16/bf16 file
// keeps its packed weights in 16 bits and widens each layer's panels right before its GEMM into
// a per-session scratch). The packed layouts of the GEMM engines are [blocks][rows][width] with
// the output channel of element (b, r, j) = b * width + j (conv2d_pack.h: width 8, rows = K;
// linear_pack.h: width 32, rows = in), so a BatchNorm scale is one double per (b, j):
//   dst[b][r][j] = scale ? float(double(widen(src[b][r][j])) * scale[b * width + j])
//                        : widen(src[b][r][j])
// which is bit for bit what nets/bn_fold.cpp computes on weights widened at load
// (double product, rounded once to fp32). widen() is exact (fp16 and bf16 are subsets of fp32).
// Threads: none; a caller splits the blocks (widen_blocks) between its threads.
#pragma once

#include <cstdint>

#include "kernels/cpu_features.h"

namespace m2d {

enum class HalfType : int { f16 = 0, bf16 = 1 };

struct WidenShape {
  int64_t blocks = 0;  // panels
  int64_t rows = 0;    // rows per panel (K)
  int width = 0;       // channels per row of a panel (8 or 32); a multiple of 8 for the SIMD variant
  HalfType type = HalfType::f16;
  int64_t floats() const { return blocks * rows * width; }
};

// One value, exact: NaN stays NaN (quiet bit set, as the F16C instruction does).
float half_to_f32_ref(uint16_t h, HalfType type);

// Blocks [b0, b1) of the panels. scale: [blocks * width] doubles or null.
void widen_panels_ref(const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0, int64_t b1);
void widen_panels_avx2(const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0, int64_t b1);
// The variant for isa (which must be cpu_supports()): AVX2 (F16C) for avx2 and avx512 (the
// conversion is bound by memory; a 512-bit variant would not be faster), else the reference.
// Shapes whose width is not a multiple of 8 always take the reference.
void widen_panels(Isa isa, const WidenShape& s, const uint16_t* src, const double* scale, float* dst, int64_t b0,
                  int64_t b1);

}  // namespace m2d

// bf16 linear layers (P; docs/precision.md): dst[n][out] = act(bf16(src) . bf16(W)^T + bias +
// residual), fp32 sums in vdpbf16ps order (kernels/gemm_bf16/gemm_bf16.h: per pair of inputs
// (2j, 2j+1) the odd product is added first, each add rounded, denormals flushed). Weights are
// packed once at load as column panels [ceil(out/32)][ceil(in/2)][32][2] bf16 (zero columns past
// out, a zero input past an odd in): a panel's pair row is two zmm loads, as the fp32 panels'
// (kernels/linear/linear_pack.h) row is. src rows are rounded to bf16 pairs into the caller's
// per-thread scratch, 8 rows at a time.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/linear/linear.h"
#include "kernels/thread_split.h"

namespace m2d {

size_t linear_bf16_packed_elems(int in, int out);  // uint16 elements
void linear_bf16_pack_out_in(int in, int out, const float* w, uint16_t* packed);  // from PyTorch's [out][in]
size_t linear_bf16_scratch_floats(int in);  // per thread

struct LinearBf16Args {
  const float* src;         // [n][in]
  const uint16_t* packed;   // linear_bf16_pack_out_in
  const float* bias;        // [out] or null
  const float* residual;    // [n][out] or null
  float* dst;               // [n][out]; must not alias src
  Activation act;
};

// Plain loops, the same rounding and order (the yardstick). Splits panels as split_range.
void linear_bf16_panels_scalar(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float* scratch);
// AVX-512 BF16 (only where cpu_has(CpuExt::avx512_bf16)); panels balanced as the fp32 linear's.
void linear_bf16_panels_avx512bf16(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float* scratch);
// The AVX-512 BF16 kernel where the CPU has it, else the scalar twin.
void linear_bf16_panels(const LinearShape& s, const LinearBf16Args& a, const ThreadSplit& t, float* scratch);

}  // namespace m2d

// The FMA throughput this machine reaches: m2d-bench's yardstick for "% of peak". Each loop runs
// 16 independent accumulator chains (more than latency x FMA pipes on any current x86 core) with
// no memory traffic, so it measures the FMA ports alone. One call is one thread's work; the
// caller runs it on every thread at once.
#pragma once

#include <cstdint>

#include "kernels/cpu_features.h"

namespace m2d {

// Runs `iters` iterations; returns the floating-point operations done (2 per lane per FMA).
// The result of the arithmetic goes to *sink so that the compiler keeps the loop.
double fma_peak_avx512(int64_t iters, float* sink);
double fma_peak_avx2(int64_t iters, float* sink);
double fma_peak_scalar(int64_t iters, float* sink);
// The loop for `isa` (which must be cpu_supports()).
double fma_peak(Isa isa, int64_t iters, float* sink);
// The bf16 dot-product peak (vdpbf16ps: 16 lanes x 2 multiply-adds, 64 flops per instruction),
// the yardstick of the bf16 engine's "% of peak"; only where cpu_has(CpuExt::avx512_bf16).
double bf16_peak_avx512bf16(int64_t iters, float* sink);
// The int8 dot-product peak (vpdpbusd: 16 lanes x 4 u8 x s8 multiply-adds, 128 ops per
// instruction), the yardstick of the int8 kernels' "% of peak"; only where cpu_has(avx512_vnni).
double int8_peak_avx512vnni(int64_t iters, float* sink);

}  // namespace m2d

// m2d-bench's entries for the bf16 engine (kernels/gemm_bf16/gemm_bf16.h), with --precision bf16:
//   peak/bf16/avx512_bf16                              the vdpbf16ps peak, GFLOP/s
//   conv2d/<layer>/bsN/gemm_conv_bf16_avx512bf16       every encoder conv2d shape
//   conv2d/<layer>/bsN/winograd_bf16_avx512bf16        the 3x3 stride-1 ones on the bf16 Winograd engine
//   linear/<layer>/bsN/linear_bf16_panels_avx512bf16   every predictor linear shape
// each with % of the bf16 peak (flops = 2 x multiply-adds, as the fp32 entries count them).
#pragma once

#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "bench/bench_util.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/linear/linear.h"

namespace m2d {

// The bf16 peak on `threads` threads (best of 40 runs); 0 where the CPU lacks AVX-512 BF16.
double bf16_peak_gflops(int threads, bool cpu_clock);

void run_bf16_benches(BenchReport& report, const std::regex& filter,
                      const std::vector<std::pair<std::string, Conv2dShape>>& convs,
                      const std::vector<std::pair<std::string, LinearShape>>& linears, const std::vector<int>& batches,
                      int threads, int repeat, bool cpu_clock, double peak);

}  // namespace m2d

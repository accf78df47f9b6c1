// m2d-bench's entries for the int8 kernels (kernels/gemm_int8/gemm_int8.h), with --precision int8:
//   peak/int8/avx512_vnni                              the vpdpbusd peak, G int8 ops/s
//   conv2d/<layer>/bsN/gemm_conv_int8_avx512vnni       every encoder conv2d shape
//   linear/<layer>/bsN/linear_int8_panels_avx512vnni   every predictor linear shape
// each with % of the int8 peak (ops = 2 x multiply-adds, as the fp32 entries count flops).
#pragma once

#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "bench/bench_util.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/linear/linear.h"

namespace m2d {

// The int8 peak on `threads` threads (best of 40 runs); 0 where the CPU lacks AVX-512 VNNI.
double int8_peak_gops(int threads, bool cpu_clock);

void run_int8_benches(BenchReport& report, const std::regex& filter,
                      const std::vector<std::pair<std::string, Conv2dShape>>& convs,
                      const std::vector<std::pair<std::string, LinearShape>>& linears, const std::vector<int>& batches,
                      int threads, int repeat, bool cpu_clock, double peak);

}  // namespace m2d

// m2d-bench's entries for the 16-bit weight widening (issue 8, kernels/eltwise/widen.h):
// widen/<layer>/<f16|bf16>[/bn]/widen_panels_<isa>, one whole layer of the paper graph widened
// into fp32 per call, split across the threads as the fast backend does. "GFLOP/s" is
// G values widened per second (flops = values).
#pragma once

#include <regex>

#include "bench/bench_util.h"

namespace m2d {

void run_widen_benches(BenchReport& report, const std::regex& filter, Isa isa, int threads, int repeat,
                       bool cpu_clock);

}  // namespace m2d

// m2d-bench's entries for the narrow transposed convolution and the small kernels (graph's
// issue-3 work): conv_transpose2d/<D1 layer with c_out < 8>/bs<b>/deconv_narrow_f32_<isa>,
// maxpool2d/E.pool, mean/E.width_mean, mean/E.step_mean, softmax/P.probs, gate/P.gate, each
// /bs<b>/<kernel>_<isa>, at the paper graph's shapes; and barrier/team/x1000 and barrier/omp/x1000
// (1000 crossings of the team region's barrier and of OpenMP's, with --threads > 1).
#pragma once

#include <regex>
#include <string>
#include <vector>

#include "bench/bench_util.h"

namespace m2d {

void run_small_benches(BenchReport& report, const std::regex& filter, const std::string& shapes_dir, Isa isa,
                       int threads, int repeat, bool cpu_clock, const std::vector<int>& batches);

}  // namespace m2d

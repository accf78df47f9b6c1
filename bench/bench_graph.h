// m2d-bench's graph entries: graph/EP/bs{1,8,32}, graph/D1/bs8, graph/full/bs8 (ms per phrase);
// on a backend other than fast the names end in /<backend> (graph/EP/bs8/onednn).
#pragma once

#include <regex>
#include <string>

#include "bench/bench_util.h"
#include "nets/exec.h"

namespace m2d {

void run_graph_benches(BenchReport& report, const std::regex& filter, const std::string& model_path, Isa isa,
                       int threads, int repeat, bool cpu_clock, Backend backend = Backend::fast, int warmup = 1);

}  // namespace m2d

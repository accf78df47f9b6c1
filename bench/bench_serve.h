// m2d-bench --serve: the graph entries on request, for a driver that interleaves m2d with other
// systems run by run (bench/compare.py). With the model loaded once, a driver can alternate short
// blocks of m2d and its peers a few milliseconds apart, so that a noisy host's bursts (seconds
// long) slow both sides of a ratio alike; separate processes per block were seconds apart.
//
// Protocol, one line each way: first the server writes {"ready": [entry names]}. Then for each
// request line "NAME REPEAT WARMUP" it writes {"name": NAME, "samples_ms": [ms per phrase, ...]}
// after WARMUP untimed and REPEAT timed runs, or {"error": "..."} for a line it cannot serve (and
// goes on). It returns at the end of input.
#pragma once

#include <iosfwd>

#include "bench/bench_graph.h"

namespace m2d {

void serve_graph_benches(GraphBench& graph, std::istream& in, std::ostream& out);

}  // namespace m2d

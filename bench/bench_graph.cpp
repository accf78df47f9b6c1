#include "bench/bench_graph.h"

namespace m2d {

void run_graph_benches(BenchReport&, const std::regex&, const std::string&, Isa, int, int) {}

}  // namespace m2d

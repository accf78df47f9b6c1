#include "bench/bench_serve.h"

#include <istream>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <string>

#include "common/error.h"

namespace m2d {

void serve_graph_benches(GraphBench& graph, std::istream& in, std::ostream& out) {
  out << nlohmann::json{{"ready", graph.names()}}.dump() << std::endl;
  std::string line;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream fields(line);
    std::string name, rest;
    long repeat = 0, warmup = 0;
    nlohmann::json reply;
    if (!(fields >> name >> repeat >> warmup) || (fields >> rest) || repeat < 1 || repeat > 100000 || warmup < 0 ||
        warmup > 100000) {
      reply = {{"error", "expected 'NAME REPEAT WARMUP' (REPEAT 1..100000, WARMUP 0..100000), got '" + line + "'"}};
    } else {
      try {
        reply = {{"name", name}, {"samples_ms", graph.run(name, int(repeat), int(warmup)).samples}};
      } catch (const Error& e) {
        reply = {{"error", e.what()}};
      }
    }
    out << reply.dump() << std::endl;  // endl: the driver waits for the line
  }
}

}  // namespace m2d

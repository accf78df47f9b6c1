// m2d-bench --serve: a driver's requests and what comes back, line by line.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_serve.h"
#include "common/error.h"

using namespace m2d;

namespace {

std::vector<nlohmann::json> serve(GraphBench& graph, const std::string& requests) {
  std::istringstream in(requests);
  std::ostringstream out;
  serve_graph_benches(graph, in, out);
  std::vector<nlohmann::json> lines;
  std::istringstream replies(out.str());
  std::string line;
  while (std::getline(replies, line)) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

}  // namespace

TEST_SUITE("bench") {
TEST_CASE("serve: ready line, timed blocks per phrase, errors answered without stopping") {
  GraphBench graph("", best_isa(), 2, Backend::fast);
  const std::vector<nlohmann::json> r =
      serve(graph, "graph/EP/bs1 2 0\n\ngraph/nothing 1 1\ngraph/EP/bs1 two 1\ngraph/EP/bs1 1 0 extra\n"
                   "graph/EP/bs1 0 1\ngraph/D1/bs8 1 1\n");
  REQUIRE(r.size() == 7);  // the blank line gets no reply
  const std::vector<std::string> names = r[0].at("ready");
  CHECK(names == std::vector<std::string>{"graph/EP/bs1", "graph/EP/bs8", "graph/EP/bs32", "graph/D1/bs8",
                                          "graph/full/bs8"});
  CHECK(r[1].at("name") == "graph/EP/bs1");
  const std::vector<double> bs1 = r[1].at("samples_ms");
  REQUIRE(bs1.size() == 2);
  for (double ms : bs1) CHECK(ms > 0);
  CHECK(r[2].at("error").get<std::string>().find("no graph entry 'graph/nothing'") != std::string::npos);
  for (int i : {3, 4, 5}) CHECK(r[size_t(i)].at("error").get<std::string>().find("expected 'NAME REPEAT WARMUP'") == 0);
  REQUIRE(r[6].at("samples_ms").size() == 1);
  CHECK(r[6].at("samples_ms")[0].get<double>() > 0);
}

TEST_CASE("GraphBench: graph entries per phrase; an unknown name is a bad argument") {
  GraphBench graph("", best_isa(), 1, Backend::fast);
  CHECK(graph.batch("graph/EP/bs8") == 8);
  CHECK(graph.macs_per_phrase("graph/EP/bs8") == doctest::Approx(1.326e9 + 4.02e6));
  const Timing t = graph.run("graph/EP/bs8", 3, 0);
  REQUIRE(t.samples.size() == 3);
  CHECK(t.best > 0);
  CHECK(t.best <= t.median);
  try {
    graph.run("graph/EP/bs2", 1, 0);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.status() == Status::bad_argument);
  }
}
}

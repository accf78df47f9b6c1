// m2d-bench's graph entries: graph/EP/bs{1,8,32}, graph/D1/bs8, graph/full/bs8 (ms per phrase);
// on a backend other than fast the names end in /<backend> (graph/EP/bs8/onednn).
#pragma once

#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "nets/exec.h"
#include "nets/model.h"

namespace m2d {

// The graph entries of one model, backend, engine cap and thread count, each prepared on its
// first run (inputs, outputs; one workspace for all) and timed on request, as often as asked:
// m2d-bench's table runs each once, --serve runs them in the blocks a driver asks for
// (bench/compare.py interleaves them with the peers').
class GraphBench {
 public:
  // model_path empty: a random paper-configuration model built in memory (timing does not
  // depend on the weights' values).
  // precision: what the model is loaded for (a CPU without it runs fp32: precision() says).
  GraphBench(const std::string& model_path, Isa isa, int threads, Backend backend,
             Precision precision = Precision::fp32);
  Precision precision() const { return model_->precision(); }
  ~GraphBench();
  GraphBench(const GraphBench&) = delete;
  GraphBench& operator=(const GraphBench&) = delete;

  // The entries this model runs, in table order (graph/D1/bs8 only with a mel decoder).
  const std::vector<std::string>& names() const { return names_; }
  // `warmup` untimed runs of entry `name`, then `repeat` timed ones; ms per phrase (the batch's
  // time / batch). Throws Error(bad_argument) for a name not in names().
  Timing run(const std::string& name, int repeat, int warmup, bool cpu_clock = false);
  // Multiply-adds per phrase of entry `name` (0 when the model is not the paper configuration,
  // whose counts these are).
  double macs_per_phrase(const std::string& name) const;
  int batch(const std::string& name) const;

 private:
  struct Case;
  Case& find(const std::string& name) const;

  Isa isa_;
  int threads_;
  Backend backend_;
  std::unique_ptr<Model> model_;
  std::vector<std::unique_ptr<Case>> cases_;
  std::vector<std::string> names_;
  Workspace ws_;
};

// Adds every graph entry that `filter` matches to the report (none: the model is not built).
void run_graph_benches(BenchReport& report, const std::regex& filter, const std::string& model_path, Isa isa,
                       int threads, int repeat, bool cpu_clock, Backend backend = Backend::fast, int warmup = 1,
                       Precision precision = Precision::fp32);

}  // namespace m2d

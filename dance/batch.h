// m2d-infer's audio mode as a function: many songs through one Pipeline, a progress bar on a
// stream (stderr), a failing song reported and skipped while the rest go on.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "dance/pipeline.h"

namespace m2d {

struct BatchSummary {
  int ok = 0, failed = 0;
  int exit_code() const { return failed ? 1 : 0; }  // docs/errors.md: 1 = some inputs failed
};

// Songs run one after another (each with options.threads threads). Each failure is printed as
// "m2d-infer: <message>" on `log`; the progress bar ("[####....] 3/10 song") goes to `log` too,
// redrawn in place when `log` is a terminal, one line per song otherwise. Errors opening the
// model or library throw (nothing can run); per-song errors never do.
BatchSummary run_batch(const PipelineOptions& options, const std::vector<std::string>& audio, std::FILE* log);

}  // namespace m2d

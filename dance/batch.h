// m2d-infer's audio mode as a function: many songs through one Pipeline, a progress bar on a
// stream (stderr), a failing song reported and skipped while the rest go on.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "common/profile.h"
#include "dance/pipeline.h"

namespace m2d {

struct BatchSummary {
  int ok = 0, failed = 0;
  int exit_code() const { return failed ? 1 : 0; }  // docs/errors.md: 1 = some inputs failed
};

struct BatchOptions {
  // Songs in flight at once, side by side, the options' threads split between them (each song
  // gets threads / songs_at_once, at least 1). 0: as many as there are threads (and songs), which
  // keeps every core busy through the serial parts of a song (decode, beat tracking, the
  // structure's eigensolver, decoding) that a second thread inside one song cannot use
  // (docs/performance.md). 1: one song after another with all the threads.
  int songs_at_once = 0;
  Profile* profile = nullptr;  // may be null; every song's stages and "model load"
  // When set, the loaded model and dance library are handed over here when run_batch returns
  // normally instead of being freed: a command-line tool that exits next lets the OS reclaim
  // them (freeing the packed weights page by page costs tens of milliseconds).
  std::shared_ptr<const void>* keep_loaded = nullptr;
};

// Each failure is printed as "m2d-infer: <message>" on `log`; the progress bar
// ("[####....] 3/10 song") goes to `log` too, redrawn in place when `log` is a terminal, one line
// per song otherwise, always in the order of `audio` whatever the order songs finish in. Errors
// opening the model or library throw (nothing can run); per-song errors never do. Each worker
// keeps its graph workspace across its songs. The results do not depend on songs_at_once.
BatchSummary run_batch(const PipelineOptions& options, const std::vector<std::string>& audio, std::FILE* log,
                       const BatchOptions& batch = {});

// The songs_at_once run_batch uses: `requested` (0: auto) capped by threads and songs, >= 1.
int batch_songs_at_once(int requested, int threads, size_t songs);

}  // namespace m2d

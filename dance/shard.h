// Catalogue batches that outgrow one machine (docs/scale.md): a manifest of songs, a shard of it
// per job index (Kubernetes Indexed Job, Slurm array task), and resumption after a killed run.
#pragma once

#include <string>
#include <vector>

namespace m2d {

// One audio path per line; blank lines and lines starting with '#' are skipped, surrounding
// whitespace is trimmed, relative paths are taken from the manifest's folder (so a manifest
// travels with its songs). Throws Error(io_error / bad_file) naming the file and line.
std::vector<std::string> read_manifest(const std::string& path);

struct Shard {
  int index = 0;  // 0-based
  int count = 1;
};

// "I/N" (0 <= I < N), or "env/N": I from JOB_COMPLETION_INDEX (Kubernetes Indexed Job), else
// SLURM_ARRAY_TASK_ID (an array 0..N-1). Throws Error(bad_argument) naming what is wrong.
Shard parse_shard(const std::string& text);

// Song i of the manifest belongs to shard i mod N: shards partition the manifest, and each gets
// a spread of the catalogue rather than one contiguous (maybe all-long) stretch of it.
std::vector<std::string> shard_songs(const std::vector<std::string>& songs, const Shard& shard);

// True when `json_path` exists and parses as a choreography (a truncated or foreign file is not
// done). Removes the temporary files a killed writer left beside it ("<json>.tmp.*").
bool choreography_done(const std::string& json_path);

}  // namespace m2d

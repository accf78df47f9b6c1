// Helpers shared by the fuzz targets (fuzz/ only; never part of the engine). The fuzzer process
// is single-threaded and owns its scratch folder, so the folder is created once per process.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

namespace m2d_fuzz {

// A private folder in /dev/shm (memory, fast) or $TMPDIR, removed at exit.
inline const std::string& scratch_dir() {
  static const std::string dir = [] {
    const char* base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : (std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
    std::string templ = std::string(base) + "/m2d-fuzz-XXXXXX";
    if (!mkdtemp(templ.data())) std::abort();
    static std::string keep = templ;
    std::atexit([] { std::string cmd = "rm -rf '" + keep + "'"; if (std::system(cmd.c_str())) {} });
    return templ;
  }();
  return dir;
}

inline void write_bytes(const std::string& path, const void* data, size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

// Splits the input at the first `sep`: what comes before, and what after (empty when absent).
inline void split(const uint8_t* data, size_t size, const std::string& sep, std::string& head, std::string& tail) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const size_t at = all.find(sep);
  head = all.substr(0, at);
  tail = at == std::string::npos ? std::string() : all.substr(at + sep.size());
}

}  // namespace m2d_fuzz

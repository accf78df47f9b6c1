// Output files that are either complete or absent. Write to "<path>.tmp.<pid>.<n>" in the same
// folder, flush, fsync, then rename over <path>; a failure (full disk, killed process, an
// exception) leaves the old file, or nothing, never half of a new one.
// A path that exists and is not a regular file (/dev/null, /dev/stdout, a FIFO) is written in
// place: renaming over it would replace the device or pipe with a regular file, and "complete
// or absent" means nothing for a stream.
#pragma once

#include <cstddef>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

namespace m2d {

class AtomicFile {
 public:
  // Opens a temporary file beside `path`. Throws Error(io_error) naming `path` when the folder
  // is missing or not writable.
  explicit AtomicFile(const std::string& path);
  ~AtomicFile();  // removes the temporary file unless commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void write(const void* data, size_t bytes);  // throws Error(io_error) on a short write
  void write(const std::string& text) { write(text.data(), text.size()); }
  // Flushes and fsyncs without renaming, so that a set of files can all be known complete
  // before any of them is committed. Throws Error(io_error) on failure (a full disk).
  void flush();
  // Flushes, fsyncs and renames onto the final path. Throws Error(io_error) on failure.
  void commit();

  const std::string& path() const { return path_; }
  bool in_place() const { return tmp_path_.empty(); }  // a device or pipe, written directly

 private:
  std::string path_, tmp_path_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

// Outputs that belong together (one song's json, svg, html, ...): all of them or none. add()
// writes one file's content to its temporary beside `path` and flushes it (fsync), so that a full
// disk shows there; commit() renames them all into place once every one is complete. An
// exception from add() or commit(), or a set destroyed before commit(), removes every temporary.
// If a rename fails midway (rare: the data are on disk already), the files this commit already
// renamed are removed too, so no new output of the set stays (a file they replaced is gone).
class AtomicFileSet {
 public:
  AtomicFileSet() = default;
  AtomicFileSet(const AtomicFileSet&) = delete;
  AtomicFileSet& operator=(const AtomicFileSet&) = delete;

  void add(const std::string& path, const void* data, size_t bytes);  // throws Error(io_error)
  void add(const std::string& path, const std::string& text) { add(path, text.data(), text.size()); }
  void commit();  // throws Error(io_error); the set is empty afterwards either way
  size_t size() const { return files_.size(); }

 private:
  std::vector<std::unique_ptr<AtomicFile>> files_;
};

// Convenience: the whole content at once.
void write_file_atomic(const std::string& path, const void* data, size_t bytes);
void write_file_atomic(const std::string& path, const std::string& text);

// Reads a whole file; throws Error(io_error) naming it when it can't.
std::string read_file(const std::string& path);

}  // namespace m2d

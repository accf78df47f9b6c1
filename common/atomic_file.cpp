#include "common/atomic_file.h"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "common/error.h"

namespace m2d {
namespace {
std::string errno_text() { return std::strerror(errno); }
std::atomic<unsigned> g_tmp_counter{0};  // unique temp names within one process, thread-safe
}  // namespace

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode)) {
    file_ = std::fopen(path.c_str(), "wb");  // in place (in_place(): tmp_path_ stays empty)
    if (!file_) throw Error(Status::io_error, path + ": cannot open for writing: " + errno_text());
    return;
  }
  tmp_path_ = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(g_tmp_counter++);
  file_ = std::fopen(tmp_path_.c_str(), "wb");
  if (!file_) throw Error(Status::io_error, path + ": cannot create output file: " + errno_text());
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  if (!committed_ && !in_place()) std::remove(tmp_path_.c_str());
}

void AtomicFile::write(const void* data, size_t bytes) {
  if (bytes == 0) return;
  if (std::fwrite(data, 1, bytes, file_) != bytes)
    throw Error(Status::io_error, path_ + ": write failed: " + errno_text());
}

void AtomicFile::flush() {
  // A device or pipe has nothing to sync (fsync fails on them with EINVAL).
  if (std::fflush(file_) != 0 || (!in_place() && ::fsync(::fileno(file_)) != 0)) {
    throw Error(Status::io_error, path_ + ": write failed: " + errno_text());
  }
}

void AtomicFile::commit() {
  flush();
  int rc = std::fclose(file_);
  file_ = nullptr;
  if (rc != 0) throw Error(Status::io_error, path_ + ": write failed: " + errno_text());
  if (!in_place() && std::rename(tmp_path_.c_str(), path_.c_str()) != 0)
    throw Error(Status::io_error, path_ + ": cannot rename the finished output into place: " + errno_text());
  committed_ = true;
}

void AtomicFileSet::add(const std::string& path, const void* data, size_t bytes) {
  try {
    auto f = std::make_unique<AtomicFile>(path);
    f->write(data, bytes);
    f->flush();
    files_.push_back(std::move(f));
  } catch (...) {
    files_.clear();  // the destructors remove the temporaries written so far
    throw;
  }
}

void AtomicFileSet::commit() {
  std::vector<std::unique_ptr<AtomicFile>> files = std::move(files_);
  files_.clear();
  size_t done = 0;
  try {
    for (; done < files.size(); ++done) files[done]->commit();
  } catch (...) {
    for (size_t i = 0; i < done; ++i)
      if (!files[i]->in_place()) std::remove(files[i]->path().c_str());
    throw;  // `files` going out of scope removes the temporaries not yet renamed
  }
}

void write_file_atomic(const std::string& path, const void* data, size_t bytes) {
  AtomicFile f(path);
  f.write(data, bytes);
  f.commit();
}

void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(Status::io_error, path + ": cannot open: " + errno_text());
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(Status::io_error, path + ": read failed");
  return ss.str();
}

}  // namespace m2d

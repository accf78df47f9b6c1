// A fresh scratch folder for a test, under the system's temporary folder, removed when the test
// process exits (set M2D_KEEP_TEST_FILES=1 to keep them for a look after a failure).
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace m2d_test {

namespace detail {
// The folders a test process made; the holder's destructor runs at exit. Test code only: the
// engine itself keeps no process state.
struct ScratchFolders {
  std::vector<std::filesystem::path> paths;
  ~ScratchFolders() {
    const char* keep = std::getenv("M2D_KEEP_TEST_FILES");
    if (keep != nullptr && *keep != '\0' && std::string(keep) != "0") return;
    std::error_code ec;
    for (const auto& p : paths) std::filesystem::remove_all(p, ec);
  }
};
inline ScratchFolders& scratch_folders() {
  static ScratchFolders folders;
  return folders;
}
}  // namespace detail

// `<tmp>/<prefix><name>_<pid>`, emptied if it exists.
inline std::string scratch_dir(const std::string& prefix, const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path p = fs::temp_directory_path() / (prefix + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  detail::scratch_folders().paths.push_back(p);
  return p.string();
}

}  // namespace m2d_test

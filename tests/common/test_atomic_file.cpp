#include <doctest/doctest.h>

#include <filesystem>
#include <string>

#include "common/atomic_file.h"
#include "common/error.h"

namespace fs = std::filesystem;

TEST_SUITE("common") {
TEST_CASE("atomic file: content appears only on commit, and an abandoned write leaves nothing") {
  fs::path dir = fs::temp_directory_path() / "m2d_test_atomic";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "out.txt").string();
  {
    m2d::AtomicFile f(path);
    f.write("half");
    CHECK_FALSE(fs::exists(path));
  }  // destroyed without commit
  CHECK_FALSE(fs::exists(path));
  CHECK(fs::is_empty(dir));
  m2d::write_file_atomic(path, std::string("whole"));
  CHECK(m2d::read_file(path) == "whole");
  fs::remove_all(dir);
}

TEST_CASE("atomic file: a missing folder is an io_error naming the path") {
  CHECK_THROWS_WITH_AS(m2d::AtomicFile("/nonexistent/dir/out.json"), doctest::Contains("/nonexistent/dir/out.json"),
                       m2d::Error);
}
}

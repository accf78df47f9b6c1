#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include <sys/stat.h>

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

TEST_CASE("atomic file: a device or a FIFO is written in place, never replaced by a regular file") {
  m2d::write_file_atomic("/dev/null", std::string("discarded"));
  CHECK(fs::is_character_file("/dev/null"));
  {
    m2d::AtomicFileSet set;
    set.add("/dev/null", std::string("discarded too"));
    set.commit();
  }
  CHECK(fs::is_character_file("/dev/null"));

  fs::path dir = fs::temp_directory_path() / "m2d_test_atomic_fifo";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string fifo = (dir / "pipe").string();
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::string got;
  std::thread reader([&] { got = m2d::read_file(fifo); });
  m2d::write_file_atomic(fifo, std::string("through the pipe"));
  reader.join();
  CHECK(got == "through the pipe");
  CHECK(fs::is_fifo(fifo));
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator()) == 1);  // no temporary beside it
  fs::remove_all(dir);
}

TEST_CASE("atomic file: a missing folder is an io_error naming the path") {
  CHECK_THROWS_WITH_AS(m2d::AtomicFile("/nonexistent/dir/out.json"), doctest::Contains("/nonexistent/dir/out.json"),
                       m2d::Error);
}

TEST_CASE("atomic file set: every file appears on commit, none before; abandoned, nothing is left") {
  const fs::path dir = fs::temp_directory_path() / "m2d_test_atomic_set";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string a = (dir / "a.json").string(), b = (dir / "b.html").string();
  {
    m2d::AtomicFileSet set;
    set.add(a, std::string("A"));
    set.add(b, std::string("B"));
    CHECK(set.size() == 2);
    CHECK_FALSE(fs::exists(a));
    CHECK_FALSE(fs::exists(b));
  }  // destroyed without commit: both temporaries go
  CHECK(fs::is_empty(dir));
  m2d::AtomicFileSet set;
  set.add(a, std::string("A"));
  set.add(b, std::string("B"));
  set.commit();
  CHECK(set.size() == 0);
  CHECK(m2d::read_file(a) == "A");
  CHECK(m2d::read_file(b) == "B");
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator()) == 2);
  fs::remove_all(dir);
}

TEST_CASE("atomic file set: a failing add removes the temporaries already written") {
  const fs::path dir = fs::temp_directory_path() / "m2d_test_atomic_set_add";
  fs::remove_all(dir);
  fs::create_directories(dir);
  m2d::AtomicFileSet set;
  set.add((dir / "a.json").string(), std::string("A"));
  CHECK_THROWS_WITH_AS(set.add((dir / "missing" / "b.html").string(), std::string("B")),
                       doctest::Contains("b.html"), m2d::Error);
  CHECK(set.size() == 0);
  CHECK(fs::is_empty(dir));
  fs::remove_all(dir);
}

TEST_CASE("atomic file set: a rename failing midway takes back the files already renamed") {
  const fs::path dir = fs::temp_directory_path() / "m2d_test_atomic_set_rename";
  fs::remove_all(dir);
  fs::create_directories(dir / "b.html");  // a non-empty folder where b.html goes: rename fails
  std::ofstream(dir / "b.html" / "keep") << "x";
  m2d::AtomicFileSet set;
  set.add((dir / "a.json").string(), std::string("A"));
  set.add((dir / "b.html").string(), std::string("B"));
  CHECK_THROWS_WITH_AS(set.commit(), doctest::Contains("b.html"), m2d::Error);
  CHECK_FALSE(fs::exists(dir / "a.json"));
  CHECK(std::distance(fs::directory_iterator(dir), fs::directory_iterator()) == 1);  // only the folder
  fs::remove_all(dir);
}
}

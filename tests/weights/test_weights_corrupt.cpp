// Truncated and bit-flipped weight files must end in an m2d::Error, never a crash and never a
// silently accepted file. Patches are made in place (pwrite/ftruncate) on one file, so the
// thousands of cases cost page-cache writes, not new files.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "nets/weight_file.h"
#include "tests/weights/weights_fixture.h"

using namespace m2d;
using namespace m2d_test;

namespace {

struct Outcome {
  int errors = 0, opened = 0, other = 0;
  std::string first_other;
  std::string first_opened;
};

void try_open(const std::string& path, Outcome& o) {
  try {
    WeightFile::open(path);
    ++o.opened;
  } catch (const Error& e) {
    ++o.errors;
    const std::string msg = e.what();
    if (msg.rfind(path + ": ", 0) != 0 && o.first_other.empty()) o.first_other = "message lacks the path: " + msg;
  } catch (const std::exception& e) {
    ++o.other;
    if (o.first_other.empty()) o.first_other = e.what();
  }
}

void pwrite_byte(int fd, uint64_t off, char c) { REQUIRE(::pwrite(fd, &c, 1, off_t(off)) == 1); }

int run(const std::string& cmd, std::string& err_text) {
  const std::string err_file = std::filesystem::temp_directory_path() / ("m2d_test_weights_err_" + std::to_string(::getpid()));
  const int rc = std::system((cmd + " 2> " + err_file).c_str());
  std::ifstream in(err_file);
  std::stringstream ss;
  ss << in.rdbuf();
  err_text = ss.str();
  std::filesystem::remove(err_file);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace

TEST_SUITE("weights") {
TEST_CASE("corruption: truncation at every offset of header, metadata and directory, and a sample in the data") {
  const std::string dir = temp_dir("truncate");
  const std::string path = write_small(dir + "/t.m2dw", 4, true, true, true);
  const std::string bytes = read_bytes(path);
  const uint64_t data_offset = get_at<uint64_t>(bytes, 32);
  std::vector<uint64_t> cuts;
  for (uint64_t n = 0; n <= data_offset; ++n) cuts.push_back(n);
  for (uint64_t n = data_offset + 1; n < bytes.size() - 64; n += 997) cuts.push_back(n);
  for (uint64_t n = bytes.size() - 64; n < bytes.size(); ++n) cuts.push_back(n);
  // descending, so each case is one ftruncate of the same file
  Outcome o;
  const int fd = ::open(path.c_str(), O_WRONLY);
  REQUIRE(fd >= 0);
  for (auto it = cuts.rbegin(); it != cuts.rend(); ++it) {
    REQUIRE(::ftruncate(fd, off_t(*it)) == 0);
    try_open(path, o);
  }
  ::close(fd);
  MESSAGE(cuts.size() << " truncations, data section at " << data_offset << " of " << bytes.size() << " bytes");
  CHECK(o.errors == int(cuts.size()));
  CHECK(o.opened == 0);
  CHECK_MESSAGE(o.first_other.empty(), o.first_other);
  std::filesystem::remove_all(dir);
}

TEST_CASE("corruption: a flipped byte anywhere in header, metadata or directory is refused") {
  const std::string dir = temp_dir("flip");
  const std::string path = write_small(dir + "/f.m2dw", 4, true, true, true);
  const std::string bytes = read_bytes(path);
  const uint64_t data_offset = get_at<uint64_t>(bytes, 32);
  Outcome o;
  int cases = 0;
  const int fd = ::open(path.c_str(), O_WRONLY);
  REQUIRE(fd >= 0);
  auto flip = [&](uint64_t off, uint8_t mask) {
    pwrite_byte(fd, off, char(bytes[off] ^ mask));
    try_open(path, o);
    pwrite_byte(fd, off, bytes[off]);
    ++cases;
  };
  for (uint64_t off = 0; off < data_offset; ++off) flip(off, 0xff);
  for (uint64_t off = 0; off < 64; ++off) {
    for (int bit = 0; bit < 8; ++bit) flip(off, uint8_t(1 << bit));
  }
  for (uint64_t off = data_offset; off < bytes.size(); off += 4099) flip(off, 0x01);
  for (uint64_t off = bytes.size() - 16; off < bytes.size(); ++off) flip(off, 0x80);
  ::close(fd);
  MESSAGE(cases << " flipped files");
  CHECK(o.errors == cases);
  CHECK(o.opened == 0);
  CHECK_MESSAGE(o.first_other.empty(), o.first_other);
  WeightFile::open(path);  // restored
  std::filesystem::remove_all(dir);
}

TEST_CASE("corruption: flips re-sealed with a valid checksum reach the parser, which never crashes") {
  // What a buggy writer (or an attacker) produces: every structural check must hold on its own.
  const std::string dir = temp_dir("reseal");
  const std::string path = write_small(dir + "/r.m2dw", 4, true, true, true);
  const std::string bytes = read_bytes(path);
  const uint64_t data_offset = get_at<uint64_t>(bytes, 32);
  Outcome header, body;
  const int fd = ::open(path.c_str(), O_WRONLY);
  REQUIRE(fd >= 0);
  std::string b = bytes;
  auto flip = [&](uint64_t off, uint8_t mask, Outcome& o) {
    b[off] = char(bytes[off] ^ mask);
    reseal(b);
    pwrite_byte(fd, off, b[off]);
    REQUIRE(::pwrite(fd, b.data() + b.size() - 16, 8, off_t(b.size() - 16)) == 8);
    const int before = o.opened;
    try_open(path, o);
    if (o.opened != before && o.first_opened.empty()) o.first_opened = "offset " + std::to_string(off) + " mask " + std::to_string(mask);
    b[off] = bytes[off];
    pwrite_byte(fd, off, bytes[off]);
  };
  for (uint64_t off = 0; off < 60; ++off) {  // 60..63 are reserved flags, ignored by v1 readers
    for (int bit = 0; bit < 8; ++bit) flip(off, uint8_t(1 << bit), header);
  }
  for (uint64_t off = 64; off < data_offset; ++off) {
    flip(off, 0xff, body);
    flip(off, 0x01, body);
  }
  reseal(b);
  REQUIRE(::pwrite(fd, b.data() + b.size() - 16, 8, off_t(b.size() - 16)) == 8);
  ::close(fd);
  MESSAGE("header: " << header.errors << " refused, " << header.opened << " opened; metadata and directory: " << body.errors
                     << " refused, " << body.opened << " opened (a changed character of a string, a float value)");
  CHECK_MESSAGE(header.opened == 0, header.first_opened);
  CHECK(header.other == 0);
  CHECK(body.other == 0);
  CHECK(body.errors > body.opened);
  CHECK_MESSAGE(header.first_other.empty(), header.first_other);
  CHECK_MESSAGE(body.first_other.empty(), body.first_other);
  std::filesystem::remove_all(dir);
}

TEST_CASE("m2d-convert verify: corrupt files exit non-zero and stderr names the file") {
  const std::string dir = temp_dir("verify");
  const std::string good = write_small(dir + "/good.m2dw");
  const std::string bytes = read_bytes(good);
  const std::string tool = std::string(M2D_BIN_DIR) + "/m2d-convert";
  std::string err;
  CHECK(run(tool + " verify " + good + " > /dev/null", err) == 0);
  CHECK(err.empty());

  write_bytes(dir + "/short.m2dw", bytes.substr(0, bytes.size() / 2));
  std::string flipped = bytes;
  flipped[200] ^= 0x55;
  write_bytes(dir + "/flipped.m2dw", flipped);
  write_bytes(dir + "/text.m2dw", "not a weight file at all, just some text long enough to pass the size check....");
  for (const char* name : {"short.m2dw", "flipped.m2dw", "text.m2dw"}) {
    CAPTURE(name);
    const std::string p = dir + "/" + name;
    CHECK(run(tool + " verify " + p + " > /dev/null", err) == exit_code(Status::bad_file));
    CHECK(err.rfind("m2d-convert: " + p + ": ", 0) == 0);
  }
  CHECK(run(tool + " verify " + dir + "/missing.m2dw > /dev/null", err) == exit_code(Status::io_error));
  CHECK(err.find("missing.m2dw") != std::string::npos);
  std::filesystem::remove_all(dir);
}
}

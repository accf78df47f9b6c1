// A weight file that changes while a model is open (weights_format.md, "a file that changes
// while it is open"): replaced by rename, truncated or overwritten in place. The answer is that
// the Model copies every tensor at build time and never touches the file afterwards, and that
// LoadMode::copy holds a private copy of the bytes; these tests hold the process to that, and
// check that the checksum catches a changed byte anywhere in the file.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "nets/model.h"
#include "nets/weight_file.h"

namespace fs = std::filesystem;

namespace {

std::string write_model(const std::string& path, unsigned seed) {
  const m2d::ModelConfig c = m2d::small_model_config(4);
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.f, 0.05f);
  m2d::WeightWriter w(c);
  for (const m2d::TensorSpec& t : m2d::expected_tensors(c)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    for (float& f : v) f = t.name.find("running_var") != std::string::npos ? 1.f : normal(rng);
    w.add(t.name, t.shape, v.data());
  }
  w.write(path);
  return path;
}

std::vector<float> logits(const m2d::Model& model) {
  std::vector<float> x(128 * 128);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i % 97) / 97.f - 0.5f;
  m2d::Outputs out;
  m2d::RunOptions o;
  o.mel = o.melody = o.rhythm = false;
  model.run(x.data(), 1, out, o);
  return out.logits.data;
}

struct TempDir {
  fs::path dir;
  TempDir() {
    dir = fs::temp_directory_path() / ("m2d_test_weight_changes_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~TempDir() { fs::remove_all(dir); }
  std::string path(const char* name) const { return (dir / name).string(); }
};

void truncate_to(const std::string& path, off_t bytes) { REQUIRE(::truncate(path.c_str(), bytes) == 0); }

}  // namespace

TEST_SUITE("errors") {
TEST_CASE("weight file: a model keeps running after its file is truncated or overwritten in place") {
  TempDir t;
  const std::string path = write_model(t.path("m.m2dw"), 1);
  for (auto mode : {m2d::WeightFile::LoadMode::map, m2d::WeightFile::LoadMode::copy}) {
    CAPTURE(static_cast<int>(mode));
    write_model(path, 1);
    const m2d::Model model(m2d::WeightFile::open(path, mode));
    const std::vector<float> before = logits(model);
    truncate_to(path, 0);  // what "> model.m2dw" does; with the mapping touched this is SIGBUS
    CHECK(logits(model) == before);
    write_model(t.path("other.m2dw"), 2);  // "cp other model.m2dw": same inode, new bytes
    {
      const std::string other = m2d::read_file(t.path("other.m2dw"));
      std::FILE* f = std::fopen(path.c_str(), "r+b");
      REQUIRE(f);
      std::fwrite(other.data(), 1, other.size(), f);
      std::fclose(f);
    }
    CHECK(logits(model) == before);
  }
}

TEST_CASE("weight file: LoadMode::copy reads the original tensors after the file is truncated") {
  TempDir t;
  const std::string path = write_model(t.path("m.m2dw"), 3);
  auto file = m2d::WeightFile::open(path, m2d::WeightFile::LoadMode::copy);
  std::vector<std::vector<float>> before;
  for (const m2d::TensorInfo& info : file->tensors()) before.push_back(file->read_f32(info.name));
  truncate_to(path, 100);
  size_t i = 0;
  for (const m2d::TensorInfo& info : file->tensors()) CHECK(file->read_f32(info.name) == before[i++]);
  // and opening the truncated file now is a clear error, not a crash
  CHECK_THROWS_WITH_AS(m2d::WeightFile::open(path), doctest::Contains("truncated"), m2d::Error);
}

TEST_CASE("weight file: replaced by rename, an open model keeps its weights and a new open sees the new ones") {
  TempDir t;
  const std::string path = write_model(t.path("m.m2dw"), 4);
  const m2d::Model old_model(m2d::WeightFile::open(path));
  const std::vector<float> before = logits(old_model);
  write_model(path, 5);  // WeightWriter writes a temporary file and renames it over `path`
  CHECK(logits(old_model) == before);
  const m2d::Model new_model(m2d::WeightFile::open(path));
  CHECK(logits(new_model) != before);
}

TEST_CASE("weight file: the checksum catches one changed byte anywhere before the trailer") {
  TempDir t;
  const std::string path = write_model(t.path("m.m2dw"), 6);
  const std::string good = m2d::read_file(path);
  // Every 61st byte (covers header, metadata, directory and data) plus the last checksummed one;
  // every 367th under the sanitizers (M2D_SANITIZED, `make check-asan`), ~3,100 opens, not 18,800.
  const size_t stride = std::getenv("M2D_SANITIZED") ? 367 : 61;
  std::vector<size_t> offsets;
  for (size_t at = 0; at + 16 < good.size(); at += stride) offsets.push_back(at);
  offsets.push_back(good.size() - 17);
  // One copy, each byte flipped in place and flipped back: the test measures the checksum, not
  // the disk (a fresh write_file_atomic per offset, with its fsync, took minutes).
  const std::string p = t.path("flipped.m2dw");
  m2d::write_file_atomic(p, good);
  const int fd = ::open(p.c_str(), O_RDWR);
  REQUIRE(fd >= 0);
  auto put = [&](size_t at, char c) {
    if (::pwrite(fd, &c, 1, static_cast<off_t>(at)) != 1) FAIL("pwrite " << p << " at " << at);
  };
  int refused = 0;
  for (size_t at : offsets) {
    CAPTURE(at);
    put(at, static_cast<char>(good[at] ^ 0x01));
    try {
      m2d::WeightFile::open(p);
      FAIL("a changed byte was accepted");
    } catch (const m2d::Error& e) {
      // A flip in the header fields may be caught by their own checks before the checksum.
      CHECK((e.status() == m2d::Status::bad_file || e.status() == m2d::Status::unsupported));
      CHECK(std::string(e.what()).rfind(p, 0) == 0);
      refused += std::string(e.what()).find("checksum mismatch") != std::string::npos;
    }
    put(at, good[at]);
  }
  ::close(fd);
  CHECK(refused > static_cast<int>(offsets.size()) / 2);
}
}

// The two implementations of weights_format.md agree: tools/m2dw.py (NumPy) reads and rewrites
// a C++-written file byte for byte, and C++ opens what tools/convert.py --random writes.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>

#include "common/error.h"
#include "common/npy.h"
#include "nets/weight_file.h"
#include "tests/weights/weights_fixture.h"

using namespace m2d;
using namespace m2d_test;

namespace {
int sh(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
const std::string kPython = std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/";
}  // namespace

TEST_SUITE("weights") {
TEST_CASE("interop: m2dw.py rewrites a C++-written file byte for byte (f32, f16 and bf16 tensors)") {
  const std::string dir = temp_dir("interop_cpp");
  ModelConfig c = small_model_config(6);
  c.model_id = "interop";
  c.frontend.fmin = 20.f;
  for (int i = 0; i < 6; ++i) {
    c.dance_ids.push_back("d" + std::to_string(i));
    c.dance_names.push_back("Dance \xc3\xa9 " + std::to_string(i));  // UTF-8 survives
    c.dance_beats.push_back(8 * (1 + i % 2));
  }
  WeightWriter w(c);
  add_random_tensors(w, 21);
  std::vector<float> z(64);
  w.add("predictor.output.bias", {6}, z.data(), DType::bf16);
  w.add("predictor.input.weight", {64, 64}, std::vector<float>(64 * 64, 0.3f).data(), DType::f16);
  const std::vector<float> m = random_transition(6, 9);
  w.add("transition", {6, 6}, m.data());
  MetaEntry extra{"vendor.tags", {}};
  extra.value.type = MetaType::array;
  extra.value.elem_type = MetaType::f64;
  extra.value.floats = {0.25, 1e-300};
  w.add_metadata(extra);
  w.write(dir + "/cpp.m2dw");
  REQUIRE(sh(kPython + "m2dw.py copy " + dir + "/cpp.m2dw " + dir + "/py.m2dw") == 0);
  CHECK(read_bytes(dir + "/cpp.m2dw") == read_bytes(dir + "/py.m2dw"));
  CHECK(sh(kPython + "m2dw.py verify " + dir + "/cpp.m2dw > /dev/null") == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("interop: C++ opens what convert.py --random writes, and m2d-convert's rewrites read back in Python") {
  const std::string dir = temp_dir("interop_py");
  const std::string path = dir + "/random.m2dw";
  REQUIRE(sh(kPython + "convert.py --random 1 --config small --k 12 --transition --dances " + path + " > /dev/null") == 0);
  auto f = WeightFile::open(path);
  const ModelConfig& c = f->config();
  CHECK(c.arch.base_width == 8);
  CHECK(c.arch.embed_dim == 64);
  CHECK(c.arch.num_classes == 12);
  CHECK(c.dance_ids.size() == 12);
  CHECK(f->has_transition());
  CHECK(f->tensors().size() == expected_tensors(c).size() + 1);
  // BN statistics are not torch's defaults (mean 0, var 1), so folding is exercised
  const std::vector<float> var = f->read_f32("encoder.stages.1.0.bn2.running_var");
  const std::vector<float> mean = f->read_f32("encoder.stages.1.0.bn2.running_mean");
  for (float v : var) CHECK((v >= 0.5f && v <= 1.5f));
  bool nonzero = false;
  for (float v : mean) nonzero |= v != 0.f;
  CHECK(nonzero);
  // the same seed gives the same file
  REQUIRE(sh(kPython + "convert.py --random 1 --config small --k 12 --transition --dances " + dir + "/again.m2dw > /dev/null") == 0);
  CHECK(read_bytes(path) == read_bytes(dir + "/again.m2dw"));

  const std::string tool = std::string(M2D_BIN_DIR) + "/m2d-convert";
  REQUIRE(sh(tool + " fp16 " + path + " " + dir + "/half.m2dw > /dev/null") == 0);
  REQUIRE(sh(tool + " strip-decoders " + dir + "/half.m2dw " + dir + "/deploy.m2dw > /dev/null") == 0);
  CHECK(sh(kPython + "m2dw.py verify " + dir + "/deploy.m2dw > /dev/null") == 0);
  auto d = WeightFile::open(dir + "/deploy.m2dw");
  CHECK_FALSE(d->config().arch.has_decoder_mel);
  CHECK(d->find("decoder_mel.deconvs.0.weight") == nullptr);
  CHECK(d->find("encoder.conv6.weight")->dtype == DType::f16);
  CHECK(d->find("encoder.conv6.bias")->dtype == DType::f32);
  CHECK(d->find("transition")->dtype == DType::f32);
  CHECK(d->file_bytes() < f->file_bytes() / 2);
  CHECK(sh(tool + " info " + dir + "/deploy.m2dw > /dev/null") == 0);
  CHECK(sh(tool + " compare " + path + " " + dir + "/half.m2dw > /dev/null") == 0);

  // set-transition: a row-stochastic [K,K] .npy goes in; a wrong shape or rows that don't sum
  // to 1 are refused (exit 2, nothing written); --remove drops it
  std::vector<float> m = random_transition(12, 4);
  npy_write_f32(dir + "/m.npy", m.data(), {12, 12});
  REQUIRE(sh(tool + " set-transition " + dir + "/deploy.m2dw " + dir + "/m.npy " + dir + "/with_m.m2dw > /dev/null") == 0);
  CHECK(WeightFile::open(dir + "/with_m.m2dw")->read_f32("transition") == m);
  m[0] += 0.5f;
  npy_write_f32(dir + "/bad.npy", m.data(), {12, 12});
  CHECK(sh(tool + " set-transition " + dir + "/deploy.m2dw " + dir + "/bad.npy " + dir + "/x.m2dw 2> /dev/null") == 2);
  npy_write_f32(dir + "/small.npy", m.data(), {3, 4});
  CHECK(sh(tool + " set-transition " + dir + "/deploy.m2dw " + dir + "/small.npy " + dir + "/x.m2dw 2> /dev/null") == 2);
  CHECK_FALSE(std::filesystem::exists(dir + "/x.m2dw"));
  REQUIRE(sh(tool + " set-transition --remove " + dir + "/with_m.m2dw " + dir + "/no_m.m2dw > /dev/null") == 0);
  CHECK_FALSE(WeightFile::open(dir + "/no_m.m2dw")->has_transition());
  std::filesystem::remove_all(dir);
}
}

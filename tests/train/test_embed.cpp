// m2d-embed --phrase-tensor writes the same u as m2d-infer --input-tensor, in the JSONL that
// m2d-coascent reads.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "common/npy.h"
#include "nets/weight_file.h"
#include "train/phrase_jsonl.h"
#include "train/rng.h"

using namespace m2d;
using namespace m2d::train;
namespace fs = std::filesystem;

TEST_CASE("m2d-embed: u per phrase as JSONL, equal to m2d-infer's u.npy") {
  const fs::path dir = "train_embed";
  fs::remove_all(dir);
  fs::create_directories(dir);
  ModelConfig config = small_model_config(8);
  WeightWriter w(config);
  Rng rng(4);
  for (const TensorSpec& t : expected_tensors(config)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    const bool var = t.name.find("running_var") != std::string::npos;
    const double fan = t.shape.size() >= 2 ? static_cast<double>(n / t.shape[0]) : 1.0;
    for (float& x : v) x = static_cast<float>(var ? rng.uniform(0.5, 1.5) : rng.normal() / std::sqrt(fan));
    w.add(t.name, t.shape, v.data());
  }
  w.write((dir / "m.m2dw").string());
  const int n = 3;
  std::vector<float> x(static_cast<size_t>(n) * config.arch.input_frames * config.arch.input_bands);
  for (float& v : x) v = static_cast<float>(rng.uniform(-1, 1));
  npy_write_f32((dir / "x.npy").string(), x.data(), {n, 1, config.arch.input_frames, config.arch.input_bands});
  const std::string bin = M2D_BIN_DIR;
  const std::string model = (dir / "m.m2dw").string();
  REQUIRE(std::system((bin + "/m2d-embed --model " + model + " --out " + (dir / "emb").string() + " --phrase-tensor " +
                       (dir / "x.npy").string() + " --song s1 --threads 1")
                          .c_str()) == 0);
  if (!fs::exists(bin + "/m2d-infer")) {
    MESSAGE("m2d-infer not built; compared with the JSONL only");
  }
  const auto recs = read_phrase_jsonl((dir / "emb" / "embeddings.jsonl").string(), false, {}, 8);
  REQUIRE(recs.size() == static_cast<size_t>(n));
  CHECK(recs[2].song == "s1");
  CHECK(recs[2].index == 2);
  CHECK(recs[0].u.size() == static_cast<size_t>(config.arch.embed_dim));
  if (fs::exists(bin + "/m2d-infer")) {
    REQUIRE(std::system((bin + "/m2d-infer --model " + model + " --input-tensor " + (dir / "x.npy").string() +
                         " --output-dir " + (dir / "infer").string())
                            .c_str()) == 0);
    const std::vector<float> u = npy_read((dir / "infer" / "u.npy").string()).to_float();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < config.arch.embed_dim; ++j) CHECK(recs[i].u[j] == u[static_cast<size_t>(i) * config.arch.embed_dim + j]);
  }
}

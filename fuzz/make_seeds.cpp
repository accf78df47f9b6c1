// Writes the generated seeds of fuzz/corpus/weight_file/: the smallest valid models (every
// decoder present or none, f32/f16/bf16, with and without a transition matrix), each followed
// by the fuzz target's control byte. Regenerate with
//   cmake --build build-fuzz --target m2d-fuzz-seeds && build-fuzz/fuzz/m2d-fuzz-seeds fuzz/corpus/weight_file
#include <cstdio>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "nets/model.h"
#include "nets/model_config.h"
#include "nets/weight_file.h"

namespace {

m2d::ModelConfig tiny(bool decoders) {
  m2d::ModelConfig c;
  c.arch.base_width = 1;
  c.arch.blocks = {1, 1, 1, 1};
  c.arch.expansion = 1;
  c.arch.embed_dim = 16;
  c.arch.predictor_hidden = 4;
  c.arch.se_width = 2;
  c.arch.resatt_blocks = 1;
  c.arch.num_classes = 3;
  c.arch.has_decoder_mel = c.arch.has_decoder_melody = c.arch.has_decoder_rhythm = decoders;
  c.model_id = "fuzz-seed";
  c.dance_ids = {"a", "b", "c"};
  c.dance_names = {"A", "B", "C"};
  c.dance_beats = {4, 8, 6};
  return c;
}

void write_seed(const std::string& dir, const std::string& name, const m2d::ModelConfig& config, m2d::DType dtype,
                bool transition, unsigned char control) {
  m2d::WeightWriter w(config);
  float x = 0.01f;
  for (const m2d::TensorSpec& t : m2d::expected_tensors(config)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    for (float& f : v) f = (x = x * 1.7f - static_cast<int>(x * 1.7f)) - 0.5f;  // deterministic, in [-0.5, 0.5)
    if (t.name.find("running_var") != std::string::npos)
      for (float& f : v) f = 1.f;
    w.add(t.name, t.shape, v.data(), dtype);
  }
  if (transition) {
    const int k = config.arch.num_classes;
    std::vector<float> m(static_cast<size_t>(k) * k, 1.f / k);
    w.add("transition", {k, k}, m.data());
  }
  const std::string tmp = dir + "/" + name + ".m2dw.tmp";
  w.write(tmp);
  m2d::Model model(m2d::WeightFile::open(tmp));  // a seed that doesn't open is no seed
  std::string bytes = m2d::read_file(tmp);
  std::remove(tmp.c_str());
  bytes += static_cast<char>(control);
  m2d::write_file_atomic(dir + "/" + name, bytes);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: m2d-fuzz-seeds DIR\n");
    return 2;
  }
  try {
    const std::string dir = argv[1];
    write_seed(dir, "tiny_f32", tiny(false), m2d::DType::f32, false, 0);
    write_seed(dir, "tiny_f16_transition_copy", tiny(false), m2d::DType::f16, true, 2);
    write_seed(dir, "tiny_bf16_decoders", tiny(true), m2d::DType::bf16, false, 0);
    write_seed(dir, "tiny_f32_raw_checksum", tiny(false), m2d::DType::f32, true, 1);
  } catch (const m2d::Error& e) {
    std::fprintf(stderr, "m2d-fuzz-seeds: %s\n", e.what());
    return m2d::exit_code(e.status());
  }
  return 0;
}

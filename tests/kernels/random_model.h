// Random weights for a whole model configuration, shared by the graph-level kernel tests (fast vs
// reference, batch invariance, oneDNN): BN variances in [0.5, 1.5], weights scaled by fan-in so
// activations stay O(1) through the trunk, every tensor from its own seed (seed0 + 1, + 2, ... in
// expected_tensors order), so a test's seed fixes its values.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "nets/model_config.h"
#include "nets/weight_file.h"
#include "tests/kernels/kernel_test_util.h"

namespace m2d_test {

inline std::map<std::string, std::vector<float>> random_model_tensors(const m2d::ModelConfig& cfg, uint32_t seed0) {
  std::map<std::string, std::vector<float>> t;
  uint32_t seed = seed0;
  for (const m2d::TensorSpec& spec : m2d::expected_tensors(cfg)) {
    int64_t count = 1, fan_in = 1;
    for (int64_t d : spec.shape) count *= d;
    for (size_t i = 1; i < spec.shape.size(); ++i) fan_in *= spec.shape[i];
    const std::string tail = ".running_var";
    const bool var = spec.name.size() > tail.size() && spec.name.compare(spec.name.size() - tail.size(), tail.size(), tail) == 0;
    const float a = spec.shape.size() >= 2 ? 1.7f / std::sqrt(float(fan_in)) : 0.5f;
    t[spec.name] = var ? random_floats(size_t(count), ++seed, 0.5f, 1.5f) : random_floats(size_t(count), ++seed, -a, a);
  }
  return t;
}

// The small configuration without decoders, 16 dances, random_model_tensors(seed), written as an
// fp32 weight file (the int8 tests quantise it); returns path.
inline std::string write_small_random_model(const std::string& path, uint32_t seed = 41) {
  m2d::ModelConfig cfg = m2d::small_model_config(16);
  cfg.arch.has_decoder_mel = cfg.arch.has_decoder_melody = cfg.arch.has_decoder_rhythm = false;
  for (int i = 0; i < 16; ++i) {
    cfg.dance_ids.push_back("dance_" + std::to_string(i));
    cfg.dance_names.push_back("Dance " + std::to_string(i));
    cfg.dance_beats.push_back(8);
  }
  const auto tensors = random_model_tensors(cfg, seed);
  m2d::WeightWriter w(cfg);
  for (const m2d::TensorSpec& t : m2d::expected_tensors(cfg)) w.add(t.name, t.shape, tensors.at(t.name).data());
  w.write(path);
  return path;
}

}  // namespace m2d_test

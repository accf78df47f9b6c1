// Small weight files for the weights tests: a deterministic random model of any configuration,
// written with WeightWriter, and byte-level helpers that patch a file and re-seal its checksum.
#pragma once

#include <unistd.h>
#include <xxhash.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "nets/weight_file.h"
#include "tests/temp_dir.h"

namespace m2d_test {

inline std::string temp_dir(const std::string& name) { return scratch_dir("m2d_test_weights_", name); }

// Values ~U(-1, 1); BN running_var ~U(0.5, 1.5) so the file is one a graph could fold.
inline void add_random_tensors(m2d::WeightWriter& w, uint32_t seed, m2d::DType dtype = m2d::DType::f32) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (const m2d::TensorSpec& t : m2d::expected_tensors(w.config())) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    const bool var = t.name.size() > 12 && t.name.compare(t.name.size() - 12, 12, ".running_var") == 0;
    for (float& x : v) x = var ? 1.f + 0.5f * u(rng) : u(rng);
    w.add(t.name, t.shape, v.data(), dtype);
  }
}

inline std::vector<float> random_transition(int k, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.01f, 1.f);
  std::vector<float> m(size_t(k) * k);
  for (int i = 0; i < k; ++i) {
    double sum = 0;
    for (int j = 0; j < k; ++j) sum += m[size_t(i) * k + j] = u(rng);
    for (int j = 0; j < k; ++j) m[size_t(i) * k + j] = float(m[size_t(i) * k + j] / sum);
  }
  return m;
}

// Narrower than small_model_config() (every tensor of the graph, ~100 KB of data), so that the
// corruption tests' tens of thousands of opens stay fast; same directory structure.
inline m2d::ModelConfig tiny_model_config(int k) {
  m2d::ModelConfig c = m2d::small_model_config(k);
  c.arch.base_width = 4;
  c.arch.expansion = 2;
  c.arch.embed_dim = 16;
  c.arch.predictor_hidden = 16;
  c.arch.se_width = 4;
  c.arch.resatt_blocks = 2;
  c.model_id = "tiny";
  return c;
}

inline std::string write_small(const std::string& path, int k = 4, bool transition = true, bool decoders = true,
                               bool tiny = false) {
  m2d::ModelConfig c = tiny ? tiny_model_config(k) : m2d::small_model_config(k);
  c.arch.has_decoder_mel = c.arch.has_decoder_melody = c.arch.has_decoder_rhythm = decoders;
  for (int i = 0; i < k; ++i) {
    c.dance_ids.push_back("dance_" + std::to_string(i));
    c.dance_names.push_back("Dance " + std::to_string(i));
    c.dance_beats.push_back(8);
  }
  m2d::WeightWriter w(c);
  add_random_tensors(w, 7);
  if (transition) {
    const std::vector<float> m = random_transition(k, 3);
    w.add("transition", {k, k}, m.data());
  }
  w.write(path);
  return path;
}

inline std::string read_bytes(const std::string& path) { return m2d::read_file(path); }
inline void write_bytes(const std::string& path, const std::string& bytes) { m2d::write_file_atomic(path, bytes); }

// The checksum in the trailer recomputed, so that a patched file reaches the parser.
inline void reseal(std::string& bytes) {
  if (bytes.size() < 16) return;
  const uint64_t sum = XXH64(bytes.data(), bytes.size() - 16, 0);
  std::memcpy(&bytes[bytes.size() - 16], &sum, 8);
}

template <class T>
T get_at(const std::string& b, size_t off) {
  T v;
  std::memcpy(&v, b.data() + off, sizeof v);
  return v;
}
template <class T>
void put_at(std::string& b, size_t off, T v) {
  std::memcpy(&b[off], &v, sizeof v);
}

// Offset of a tensor's directory entry (its u64 name length), found by its length-prefixed name.
inline size_t directory_entry(const std::string& b, const std::string& name) {
  std::string needle(8, '\0');
  const uint64_t n = name.size();
  std::memcpy(&needle[0], &n, 8);
  return b.find(needle + name);
}

}  // namespace m2d_test

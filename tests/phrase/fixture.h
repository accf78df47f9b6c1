// Corpus fixtures for the phrase tests: arrays of the bundled <clip>.ref.npz (tests/data/corpus)
// extracted once per run to .npy by npz_extract.py (the engine has no zip reader of its own),
// then read with common/npy.h.
#pragma once

#include <cstdlib>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/npy.h"
#include "tests/corpus.h"

namespace m2d_test {

// A file of the bundled clips.
inline std::string corpus(const std::string& file) { return data_corpus(file); }

// Extracts `keys` of <clip>.ref.npz into phrase_fixtures/<clip>/ under the build folder.
inline std::string extract(const std::string& clip, const std::vector<std::string>& keys) {
  const std::string out = "phrase_fixtures/" + clip;
  std::string cmd = std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tests/phrase/npz_extract.py " +
                    corpus(clip + ".ref.npz") + " " + out;
  for (const auto& k : keys) cmd += " " + k;
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("fixture extraction failed: " + cmd);
  return out;
}

// A 2-D array [rows x cols] (C order in the file) as an Eigen matrix; 1-D as a column.
inline Eigen::MatrixXf load_matrix(const std::string& dir, const std::string& key) {
  m2d::NpyArray a = m2d::npy_read(dir + "/" + key + ".npy");
  std::vector<float> v = a.to_float();
  const int rows = a.shape.empty() ? 1 : static_cast<int>(a.shape[0]);
  const int cols = a.shape.size() > 1 ? static_cast<int>(a.shape[1]) : 1;
  Eigen::MatrixXf m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m(r, c) = v[static_cast<size_t>(r) * cols + c];
  return m;
}

inline std::vector<int> load_ints(const std::string& dir, const std::string& key) {
  m2d::NpyArray a = m2d::npy_read(dir + "/" + key + ".npy");
  std::vector<float> v = a.to_float();
  return std::vector<int>(v.begin(), v.end());
}

inline std::vector<double> load_doubles(const std::string& dir, const std::string& key) {
  std::vector<float> v = m2d::npy_read(dir + "/" + key + ".npy").to_float();
  return std::vector<double>(v.begin(), v.end());
}

}  // namespace m2d_test

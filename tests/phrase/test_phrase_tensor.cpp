#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/npy.h"
#include "phrase/phrase_tensor.h"

TEST_SUITE("phrase") {
TEST_CASE("phrase tensor: the time resize equals torch interpolate(linear, align_corners=False)") {
  // Sizes below, at and above 128 rows, including 1 row; torch computes the expectation.
  const std::vector<int> rows = {1, 2, 5, 77, 128, 129, 300, 1000};
  const int cols = 3;
  std::vector<std::vector<float>> srcs;
  std::string script = "import numpy as np, torch\n";
  for (int r : rows) {
    std::vector<float> src(static_cast<size_t>(r) * cols);
    for (size_t i = 0; i < src.size(); ++i) src[i] = std::sin(0.37f * static_cast<float>(i)) * 50.f - 20.f;
    const std::string in = "phrase_resize_in_" + std::to_string(r) + ".npy";
    m2d::npy_write_f32(in, src.data(), {r, cols});
    script += "x = torch.from_numpy(np.load('" + in + "')).T[None]\n"
              "y = torch.nn.functional.interpolate(x, size=128, mode='linear', align_corners=False)[0].T\n"
              "np.save('phrase_resize_out_" + std::to_string(r) + ".npy', y.contiguous().numpy())\n";
    srcs.push_back(src);
  }
  m2d::write_file_atomic("phrase_resize.py", script);
  REQUIRE(std::system((std::string(M2D_PYTHON) + " phrase_resize.py").c_str()) == 0);
  for (size_t k = 0; k < rows.size(); ++k) {
    const int r = rows[k];
    CAPTURE(r);
    const std::vector<float> want = m2d::npy_read("phrase_resize_out_" + std::to_string(r) + ".npy").to_float();
    std::vector<float> got(static_cast<size_t>(128) * cols);
    m2d::resize_time_linear(srcs[k].data(), r, cols, got.data(), 128);
    float worst = 0;
    for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(got[i] - want[i]));
    CHECK(worst <= 1e-5f);
  }
}

TEST_CASE("phrase tensor: frames of a phrase, normalisation and layout") {
  m2d::PhraseTensorConfig cfg;
  Eigen::MatrixXf db(4, 200);  // [n_mels x frames]
  for (int m = 0; m < 4; ++m)
    for (int t = 0; t < 200; ++t) db(m, t) = -80.f + m + 0.1f * t;
  m2d::Phrase p;
  p.start = 0;
  p.end = 128 * 512.0 / 22050;  // exactly 128 frames: the resize is then the identity
  const std::vector<float> x = m2d::phrase_tensors(db, {p}, cfg);
  REQUIRE(x.size() == 128u * 4);
  for (int t = 0; t < 128; ++t)
    for (int m = 0; m < 4; ++m) CHECK(x[t * 4 + m] == doctest::Approx((db(m, t) + 40.f) / 40.f).epsilon(1e-6));
  int a, b;
  m2d::phrase_frames(5.0, 5.0, 100, cfg, &a, &b);  // past the end, empty: still one frame
  CHECK(a == 99);
  CHECK(b == 100);
  cfg.norm_scale = 0;
  CHECK_THROWS(m2d::phrase_tensors(db, {p}, cfg));
}
}

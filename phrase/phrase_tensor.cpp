// Phrase tensors; see phrase_tensor.h. The resize is checked against torch in
// tests/phrase/test_phrase_tensor.cpp.
#include "phrase/phrase_tensor.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {

void validate(const PhraseTensorConfig& c) {
  if (c.frames < 1) throw Error(Status::bad_argument, "phrase tensor: frames = " + std::to_string(c.frames) + " must be >= 1");
  if (!(c.norm_scale != 0) || !std::isfinite(c.norm_scale) || !std::isfinite(c.norm_offset))
    throw Error(Status::bad_argument, "phrase tensor: norm_scale must be finite and non-zero, norm_offset finite");
  if (c.sample_rate <= 0 || c.hop_length <= 0)
    throw Error(Status::bad_argument, "phrase tensor: sample_rate and hop_length must be > 0");
}

void resize_time_linear(const float* src, int src_rows, int cols, float* dst, int dst_rows) {
  // torch: scale = in/out as float; src index = scale * (i + 0.5) - 0.5, clamped at 0.
  const float scale = static_cast<float>(src_rows) / static_cast<float>(dst_rows);
  for (int i = 0; i < dst_rows; ++i) {
    float s = scale * (static_cast<float>(i) + 0.5f) - 0.5f;
    if (s < 0) s = 0;
    const int i0 = static_cast<int>(s);
    const int i1 = i0 + (i0 < src_rows - 1 ? 1 : 0);
    const float l1 = s - static_cast<float>(i0), l0 = 1.f - l1;
    const float* a = src + static_cast<size_t>(i0) * cols;
    const float* b = src + static_cast<size_t>(i1) * cols;
    float* d = dst + static_cast<size_t>(i) * cols;
    for (int c = 0; c < cols; ++c) d[c] = l0 * a[c] + l1 * b[c];
  }
}

void phrase_frames(double start, double end, int n_frames, const PhraseTensorConfig& cfg, int* first, int* last) {
  const double fps = static_cast<double>(cfg.sample_rate) / cfg.hop_length;
  int a = static_cast<int>(std::lround(start * fps)), b = static_cast<int>(std::lround(end * fps));
  a = std::clamp(a, 0, std::max(0, n_frames - 1));
  b = std::clamp(b, a + 1, std::max(a + 1, n_frames));
  *first = a;
  *last = b;
}

std::vector<float> phrase_tensors(const Eigen::MatrixXf& mel_db, const std::vector<Phrase>& phrases,
                                  const PhraseTensorConfig& cfg) {
  validate(cfg);
  const int n_mels = static_cast<int>(mel_db.rows()), n_frames = static_cast<int>(mel_db.cols());
  if (n_mels == 0 || n_frames == 0)
    throw Error(Status::bad_argument, "phrase tensor: the mel spectrogram is empty (" + std::to_string(n_mels) + "x" +
                                          std::to_string(n_frames) + ")");
  const size_t per = static_cast<size_t>(cfg.frames) * n_mels;
  std::vector<float> out(per * phrases.size());
  std::vector<float> src;
  for (size_t p = 0; p < phrases.size(); ++p) {
    int a, b;
    phrase_frames(phrases[p].start, phrases[p].end, n_frames, cfg, &a, &b);
    const int rows = b - a;
    // Transpose to [time x band] and normalise first: the resize is linear, so the order of the
    // two affine steps does not change the result beyond rounding, and this way it is torch's.
    src.resize(static_cast<size_t>(rows) * n_mels);
    for (int t = 0; t < rows; ++t)
      for (int m = 0; m < n_mels; ++m) src[static_cast<size_t>(t) * n_mels + m] = (mel_db(m, a + t) - cfg.norm_offset) / cfg.norm_scale;
    resize_time_linear(src.data(), rows, n_mels, out.data() + p * per, cfg.frames);
  }
  return out;
}

}  // namespace m2d

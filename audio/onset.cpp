#include "audio/onset.h"

#include <algorithm>
#include <string>

#include "audio/db.h"
#include "common/error.h"

namespace m2d {

std::vector<float> onset_strength(const Matrix& s, const OnsetConfig& c) {
  if (c.lag < 1) throw Error(Status::bad_argument, "onset: lag = " + std::to_string(c.lag) + " is not >= 1");
  if (c.hop_length < 1) throw Error(Status::bad_argument, "onset: hop_length = " + std::to_string(c.hop_length) + " is not >= 1");
  DbConfig db;
  db.ref_max = false;
  db.ref_value = 1.f;
  db.amin = c.amin;
  db.top_db = c.top_db;
  const Matrix sdb = power_to_db(s, db);
  const int64_t T = s.cols, M = s.rows;
  std::vector<float> out(static_cast<size_t>(T), 0.f);
  const int64_t shift = c.lag + (c.center ? c.n_fft / (2 * c.hop_length) : 0);
  std::vector<float> col(static_cast<size_t>(M));
  for (int64_t t = 0; t + c.lag < T; ++t) {
    const int64_t dst = t + shift;
    if (dst >= T) break;
    for (int64_t m = 0; m < M; ++m) {
      const float d = sdb.at(m, t + c.lag) - sdb.at(m, t);
      col[static_cast<size_t>(m)] = std::max(0.f, d);
    }
    float v = 0.f;
    if (c.aggregate == OnsetAggregate::mean) {
      // numpy's mean over axis 0 of a C-order array: rows added in order, float32.
      float acc = 0.f;
      for (float x : col) acc += x;
      v = acc / static_cast<float>(M);
    } else {
      std::vector<float>& w = col;
      const size_t h = w.size() / 2;
      std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(h), w.end());
      const float hi = w[h];
      if (w.size() % 2) {
        v = hi;
      } else {
        const float lo = *std::max_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(h));
        v = (lo + hi) / 2.f;
      }
    }
    out[static_cast<size_t>(dst)] = v;
  }
  return out;
}

}  // namespace m2d

#include "audio/onset.h"

#include <algorithm>
#include <string>

#include "audio/db.h"
#include "common/error.h"

namespace m2d {

std::vector<float> onset_strength(const Matrix& s, const OnsetConfig& c) {
  DbConfig db;
  db.ref_max = false;
  db.ref_value = 1.f;
  db.amin = c.amin;
  db.top_db = c.top_db;
  return onset_strength_from_db(power_to_db(s, db), c);
}

std::vector<float> onset_strength_from_db(const Matrix& sdb, const OnsetConfig& c) {
  if (c.lag < 1) throw Error(Status::bad_argument, "onset: lag = " + std::to_string(c.lag) + " is not >= 1");
  if (c.hop_length < 1) throw Error(Status::bad_argument, "onset: hop_length = " + std::to_string(c.hop_length) + " is not >= 1");
  const int64_t T = sdb.cols, M = sdb.rows;
  std::vector<float> out(static_cast<size_t>(T), 0.f);
  const int64_t shift = c.lag + (c.center ? c.n_fft / (2 * c.hop_length) : 0);
  const int64_t n_diff = std::max<int64_t>(0, std::min(T - c.lag, T - shift));  // differences that survive the cut
  if (n_diff == 0 || M == 0) return out;
  if (c.aggregate == OnsetAggregate::mean) {
    // numpy's mean over axis 0 of a C-order array: rows added in order in float32, then divided.
    std::vector<float> acc(static_cast<size_t>(n_diff), 0.f);
    for (int64_t m = 0; m < M; ++m) {
      const float* row = sdb.data.data() + static_cast<size_t>(m * T);
      for (int64_t t = 0; t < n_diff; ++t) acc[static_cast<size_t>(t)] += std::max(0.f, row[t + c.lag] - row[t]);
    }
    for (int64_t t = 0; t < n_diff; ++t) out[static_cast<size_t>(t + shift)] = acc[static_cast<size_t>(t)] / static_cast<float>(M);
    return out;
  }
  std::vector<float> col(static_cast<size_t>(M));
  for (int64_t t = 0; t < n_diff; ++t) {
    for (int64_t m = 0; m < M; ++m) col[static_cast<size_t>(m)] = std::max(0.f, sdb.at(m, t + c.lag) - sdb.at(m, t));
    const size_t h = col.size() / 2;
    std::nth_element(col.begin(), col.begin() + static_cast<std::ptrdiff_t>(h), col.end());
    float v = col[h];
    if (col.size() % 2 == 0) v = (*std::max_element(col.begin(), col.begin() + static_cast<std::ptrdiff_t>(h)) + v) / 2.f;
    out[static_cast<size_t>(t + shift)] = v;
  }
  return out;
}

}  // namespace m2d

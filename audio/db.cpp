#include "audio/db.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {

Matrix power_to_db(const Matrix& s, const DbConfig& c) {
  if (!(c.amin > 0)) throw Error(Status::bad_argument, "power_to_db: amin = " + std::to_string(c.amin) + " is not > 0");
  if (!c.ref_max && !(c.ref_value > 0))
    throw Error(Status::bad_argument, "power_to_db: ref = " + std::to_string(c.ref_value) + " is not > 0");
  float ref = c.ref_value;
  if (c.ref_max) {
    ref = 0.f;
    for (float v : s.data) ref = std::max(ref, v);
  }
  const float ref_db = static_cast<float>(10.0 * std::log10(std::max(static_cast<double>(c.amin), static_cast<double>(ref))));
  Matrix out;
  out.rows = s.rows;
  out.cols = s.cols;
  out.data.resize(s.data.size());
  float top = -INFINITY;
  for (size_t i = 0; i < s.data.size(); ++i) {
    const float v = static_cast<float>(10.0 * std::log10(static_cast<double>(std::max(c.amin, s.data[i]))));
    out.data[i] = v - ref_db;
    top = std::max(top, out.data[i]);
  }
  if (c.top_db >= 0 && !out.data.empty()) {
    const float floor_db = top - c.top_db;
    for (float& v : out.data) v = std::max(v, floor_db);
  }
  return out;
}

}  // namespace m2d

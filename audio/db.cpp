#include "audio/db.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {

namespace {

void check(const DbConfig& c) {
  if (!(c.amin > 0)) throw Error(Status::bad_argument, "power_to_db: amin = " + std::to_string(c.amin) + " is not > 0");
  if (!c.ref_max && !(c.ref_value > 0))
    throw Error(Status::bad_argument, "power_to_db: ref = " + std::to_string(c.ref_value) + " is not > 0");
}

// 10*log10(max(amin, S)) in float32, as numpy evaluates it on a float32 array.
Matrix log_power(const Matrix& s, float amin) {
  Matrix out;
  out.rows = s.rows;
  out.cols = s.cols;
  out.data.resize(s.data.size());
  for (size_t i = 0; i < s.data.size(); ++i) out.data[i] = 10.0f * std::log10(std::max(amin, s.data[i]));
  return out;
}

// The reference term: float64 log of the (float32) reference, then rounded to float32, as numpy
// does when a float64 scalar meets a float32 array.
float ref_db_of(const Matrix& s, const DbConfig& c) {
  float ref = c.ref_value;
  if (c.ref_max) {
    ref = 0.f;
    for (float v : s.data) ref = std::max(ref, v);
  }
  return static_cast<float>(10.0 * std::log10(std::max(static_cast<double>(c.amin), static_cast<double>(ref))));
}

void subtract_and_floor(Matrix& m, float ref_db, float top_db) {
  float top = -INFINITY;
  for (float& v : m.data) {
    v -= ref_db;
    top = std::max(top, v);
  }
  if (top_db >= 0 && !m.data.empty()) {
    const float floor_db = top - top_db;
    for (float& v : m.data) v = std::max(v, floor_db);
  }
}

}  // namespace

Matrix power_to_db(const Matrix& s, const DbConfig& c) {
  check(c);
  Matrix out = log_power(s, c.amin);
  subtract_and_floor(out, ref_db_of(s, c), c.top_db);
  return out;
}

DbViews power_to_db_views(const Matrix& s, const DbConfig& c) {
  check(c);
  DbViews v;
  v.ref_one = log_power(s, c.amin);
  v.with_ref = v.ref_one;
  subtract_and_floor(v.with_ref, ref_db_of(s, c), c.top_db);
  DbConfig one = c;
  one.ref_max = false;
  one.ref_value = 1.f;
  subtract_and_floor(v.ref_one, ref_db_of(s, one), c.top_db);
  return v;
}

}  // namespace m2d

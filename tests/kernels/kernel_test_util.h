// Helpers shared by the kernel tests: seeded random data, 64-byte aligned buffers, the error
// measure every "variant matches the reference" check uses.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <random>
#include <vector>

#include "kernels/thread_split.h"

namespace m2d_test {

// Relative error of a fast kernel against its reference: the largest absolute difference over
// the largest reference magnitude. Per-element relative error is meaningless next to zero, and a
// different summation order moves each output by a few ulps of the largest partial sum.
constexpr double kKernelRelTolerance = 1e-5;

inline double max_rel_error(const float* got, const float* want, size_t count) {
  double diff = 0, scale = 0;
  for (size_t i = 0; i < count; ++i) {
    if (!std::isfinite(got[i])) return INFINITY;
    diff = std::max(diff, double(std::fabs(got[i] - want[i])));
    scale = std::max(scale, double(std::fabs(want[i])));
  }
  return diff / std::max(scale, 1e-30);
}

// Cosine similarity of two vectors (double sums): how close a reduced-precision output is to fp32's.
inline double cosine(const float* a, const float* b, size_t n) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < n; ++i) ab += double(a[i]) * b[i], aa += double(a[i]) * a[i], bb += double(b[i]) * b[i];
  return ab / std::sqrt(aa * bb);
}

struct FreeDeleter {
  void operator()(float* p) const { std::free(p); }
};
using AlignedFloats = std::unique_ptr<float[], FreeDeleter>;

inline AlignedFloats aligned_floats(size_t count) {
  const size_t bytes = (count * sizeof(float) + 63) / 64 * 64 + 64;
  return AlignedFloats(static_cast<float*>(std::aligned_alloc(64, bytes)));
}

inline std::vector<float> random_floats(size_t count, uint32_t seed, float lo = -1.f, float hi = 1.f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(lo, hi);
  std::vector<float> v(count);
  for (float& x : v) x = dist(rng);
  return v;
}

// Runs body(split) for every thread index of a `threads`-way split, one after the other: the
// shares must be disjoint and together cover the output, whichever order they run in.
template <class Body>
void for_each_share(int threads, Body&& body) {
  for (int i = threads - 1; i >= 0; --i) body(m2d::ThreadSplit{i, threads});
}

}  // namespace m2d_test

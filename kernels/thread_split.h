// How a kernel call shares its work between the threads of the caller's parallel region.
// Kernels start no threads: the plan (nets/) opens one `omp parallel num_threads(T)` region and
// every thread calls the kernel with its own ThreadSplit; each thread writes a disjoint part of
// dst, so no barrier or lock is taken inside a kernel (the engines that balance their items only
// claim them with atomic counters: kernels/work_claims.h). The caller puts a barrier between layers.
#pragma once

#include <cstdint>

namespace m2d {

struct WorkClaims;  // kernels/work_claims.h

struct ThreadSplit {
  int index = 0;  // this thread, in [0, count)
  int count = 1;  // threads taking part in this call, >= 1
  // Set by the caller for kernels that balance their items (kernels/work_claims.h): the shared
  // claim counters of this call. Null: every thread computes exactly its split_range share.
  WorkClaims* claims = nullptr;
};

struct IndexRange {
  int64_t begin = 0, end = 0;
  int64_t size() const { return end - begin; }
};

// The contiguous share [begin, end) of n items that thread t takes; shares differ by at most one
// item, so a split of 2 threads over 3 items is 2 + 1, never 3 + 0.
inline IndexRange split_range(int64_t n, const ThreadSplit& t) {
  const int64_t q = n / t.count, r = n % t.count;
  const int64_t begin = t.index * q + (t.index < r ? t.index : r);
  return {begin, begin + q + (t.index < r ? 1 : 0)};
}

}  // namespace m2d

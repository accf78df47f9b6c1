// Work sharing that adapts to a slow core: a kernel call's items are split into one contiguous
// range per thread, as split_range does, and each thread runs its own items in order from the
// front; a thread that has run out of its own takes unclaimed items from the back of another's
// range, as long as that leaves the owner `leave` of them (default one). Every item is claimed
// by exactly one thread, and an item's result does not depend on who computes it, so the output
// is the same bit for bit whoever runs what.
//
// Why: on the 2-vCPU hosts this targets, one vCPU is often 15-30% slower than the other for
// seconds at a time (its core shared with a neighbour). With a static split the faster thread
// then waits at every layer's barrier: measured 1.3-1.6 ms of waiting per batch-1 phrase of ~8 ms
// (docs/decisions/002-conv-engine.md). Taking from the back keeps the owner's order (and what it
// prefetched for its next item); leaving it one item keeps a nearly balanced layer static (a
// stolen item's output then sits in the other core's cache for the next layer). Where outputs
// are small and weights dominate (one 16-column panel: stage 3 at batch 1), leave = 0.
//
// The counters live in the caller (nets/exec.h): one WorkClaims per call, all zero when the call
// starts, no thread claiming from it once the call's barrier is passed. ThreadSplit::claims null
// (tests, benchmarks, single calls) means the static split: each thread its own range, no stealing.
#pragma once

#include <atomic>
#include <cstdint>

#include "kernels/thread_split.h"

namespace m2d {

// Per thread: how many items of its range have been claimed from the front (by the owner, low 32
// bits) and from the back (by the others, high 32 bits), in one word so that a claim sees both.
// A cache line each, so a thread's own claims do not contend with the other's.
struct WorkClaims {
  static constexpr int kMaxThreads = 16;  // more threads: the static split (ClaimIterator)
  struct alignas(64) Counter {
    std::atomic<uint64_t> taken{0};
  };
  Counter per_thread[kMaxThreads];
  void reset(int thread) { per_thread[thread].taken.store(0, std::memory_order_relaxed); }
};

// Walks the items [0, n) thread t computes: its own range first, in order, then (when t.claims is
// set) the others' last unclaimed items while their owners still have more than `leave` left.
class ClaimIterator {
 public:
  ClaimIterator(const ThreadSplit& t, int64_t n, int64_t leave = 1)
      : t_(t),
        n_(n),
        leave_(leave),
        claims_(t.count > 1 && t.count <= WorkClaims::kMaxThreads ? t.claims : nullptr),
        own_(split_range(n, t)),
        next_own_(own_.begin) {}

  // The next item into *item; false when this thread has nothing more to do.
  bool next(int64_t* item) {
    if (!claims_) {
      if (next_own_ >= own_.end) return false;
      *item = next_own_++;
      return true;
    }
    if (!own_done_) {
      // Relaxed: a claim only has to be unique; what the items read was ordered by the barrier
      // before the call, what they write is ordered by the barrier after it.
      const uint64_t was = claims_->per_thread[t_.index].taken.fetch_add(1, std::memory_order_relaxed);
      const int64_t front = int64_t(was & 0xffffffffu), back = int64_t(was >> 32);
      if (front + back < own_.size()) {
        *item = own_.begin + front;
        return true;
      }
      own_done_ = true;  // the front count ran past: harmless, the back claims check the sum
    }
    for (int v = 1; v < t_.count; ++v) {
      const int r = (t_.index + v) % t_.count;
      const IndexRange range = split_range(n_, ThreadSplit{r, t_.count});
      std::atomic<uint64_t>& taken = claims_->per_thread[r].taken;
      uint64_t was = taken.load(std::memory_order_relaxed);
      for (;;) {
        const int64_t front = int64_t(was & 0xffffffffu), back = int64_t(was >> 32);
        if (range.size() - front - back <= leave_) break;  // the owner's last `leave`
        if (taken.compare_exchange_weak(was, was + (uint64_t(1) << 32), std::memory_order_relaxed)) {
          *item = range.end - 1 - back;
          return true;
        }
      }
    }
    return false;
  }

  // The item this thread will most likely run after `item` (the next of its own range, unless
  // another thread takes it first), or -1: what to prefetch for. Only a guess; never a claim.
  int64_t likely_next(int64_t item) const {
    return !own_done_ && item >= own_.begin && item + 1 < own_.end ? item + 1 : -1;
  }

 private:
  ThreadSplit t_;
  int64_t n_;
  int64_t leave_;
  WorkClaims* claims_;
  IndexRange own_;
  int64_t next_own_;
  bool own_done_ = false;
};

}  // namespace m2d

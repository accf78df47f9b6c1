// The barrier between the layers of one exec_team region (nets/exec.h): a counter and a
// generation word, spun on for a while, then waited on with sched_yield.
//
// Why not `#pragma omp barrier`: libgomp's barrier costs ~1.1-1.3 us per crossing for 2 threads
// on the 2-vCPU hosts this targets, this one 0.07-0.4 us (m2d-bench barrier/team vs barrier/omp),
// and the encoder crosses one per layer (~55 per phrase; the predictor's ~17 more in the team).
//
// The yield after the spin keeps an oversubscribed host usable (several servers' teams on the same
// cores: a thread whose partner is descheduled gives its core away instead of spinning through the
// partner's time slice); inside a balanced run the waits are a few microseconds, well under it.
//
// Memory order: every thread's writes before wait() happen before every thread's reads after it.
// Each arrival is a release on `arrived_` (an RMW, so later arrivals continue its release
// sequence); the last arrival acquires them all, then releases the new generation, which the
// waiters acquire.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace m2d {

class TeamBarrier {
 public:
  // Spin this long before yielding: far above a balanced layer's wait (2-10 us), far below a
  // scheduler time slice (~3-4 ms).
  static constexpr std::chrono::microseconds kSpin{100};

  TeamBarrier() = default;
  TeamBarrier(const TeamBarrier&) = delete;
  TeamBarrier& operator=(const TeamBarrier&) = delete;

  // The team's size, before anyone waits (exec_team: once the region knows it, under omp single).
  // spin false: more threads than CPUs, where a spinning waiter only delays the thread it waits
  // for; it yields from the first poll (libgomp throttles its spin the same way).
  void set_threads(int threads, bool spin = true) {
    threads_ = threads;
    spin_ = spin;
  }

  // Returns once all `threads` threads have called wait() for this crossing.
  void wait() {
    const uint32_t gen = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) == threads_ - 1) {
      // Last to arrive: nobody touches arrived_ again before seeing the new generation.
      arrived_.store(0, std::memory_order_relaxed);
      generation_.store(gen + 1, std::memory_order_release);
      return;
    }
    if (!spin_) {
      while (generation_.load(std::memory_order_acquire) == gen) std::this_thread::yield();
      return;
    }
    int polls = 0;
    std::chrono::steady_clock::time_point yield_after{};
    while (generation_.load(std::memory_order_acquire) == gen) {
      relax();
      // The clock is read every 64 polls only (a read costs ~20 ns; a poll with a pause ~15-60).
      if ((++polls & 63) != 0) continue;
      const auto now = std::chrono::steady_clock::now();
      if (polls == 64) yield_after = now + kSpin;
      else if (now >= yield_after) std::this_thread::yield();
    }
  }

 private:
  static void relax() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
  }

  int threads_ = 1;
  bool spin_ = true;
  // Separate lines: the waiters poll generation_ while the late threads' arrivals hit arrived_.
  alignas(64) std::atomic<int> arrived_{0};
  alignas(64) std::atomic<uint32_t> generation_{0};
};

}  // namespace m2d

// The team region's barrier (nets/team_barrier.h): nobody leaves a crossing before everyone has
// arrived, and what a thread wrote before it is what the others read after it, over many
// crossings, with 2-4 threads, when a late thread makes the others wait past the spin (yield), and
// without the spin (more threads than CPUs).
#include <doctest/doctest.h>
#include <omp.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "nets/exec.h"
#include "nets/team_barrier.h"

namespace {

// Each crossing c: every thread writes c into its slot of a plain array, waits, checks every slot
// holds c, waits again (so nobody overwrites a slot another is still reading). Returns the number
// of wrong reads.
int run_crossings(int threads, int crossings, int late_every, bool spin = true) {
  m2d::TeamBarrier barrier;
  std::vector<int> slots(size_t(threads) * 16, -1);  // a cache line each
  std::atomic<int> wrong{0};
#pragma omp parallel num_threads(threads)
  {
#pragma omp single
    barrier.set_threads(omp_get_num_threads(), spin);
    const int t = omp_get_thread_num(), team = omp_get_num_threads();
    for (int c = 0; c < crossings; ++c) {
      // Past the spin (TeamBarrier::kSpin): the others go on to yield.
      if (late_every > 0 && c % late_every == 0 && t == c % team)
        std::this_thread::sleep_for(m2d::TeamBarrier::kSpin * 2);
      slots[size_t(t) * 16] = c;
      barrier.wait();
      for (int o = 0; o < team; ++o)
        if (slots[size_t(o) * 16] != c) wrong.fetch_add(1, std::memory_order_relaxed);
      barrier.wait();
    }
  }
  return wrong.load();
}

}  // namespace

TEST_CASE("team barrier: every thread's writes before a crossing are seen by all after it") {
  CHECK(run_crossings(2, 20000, 0) == 0);
  // More threads than this machine's 2 cores: waits past the spin, so fewer crossings.
  CHECK(run_crossings(3, 500, 0) == 0);
  CHECK(run_crossings(4, 500, 0) == 0);
}

TEST_CASE("team barrier: a thread that arrives after the spin has run out (the others yield)") {
  CHECK(run_crossings(2, 200, 10) == 0);
  CHECK(run_crossings(3, 200, 7) == 0);
}

TEST_CASE("team barrier: without the spin (more threads than CPUs) every wait yields") {
  CHECK(run_crossings(2, 2000, 0, false) == 0);
  CHECK(run_crossings(4, 500, 0, false) == 0);
  CHECK(run_crossings(3, 100, 7, false) == 0);
}

TEST_CASE("team barrier: exec_team's calls are ordered by it (each call reads the previous one's output)") {
  m2d::ExecContext ctx;
  ctx.threads = 2;
  const int64_t n = 4096;
  std::vector<int64_t> a(n, 0), b(n, 0);
  bool saw_barrier = false;
  m2d::exec_team(ctx, [&](const m2d::ExecContext& team) {
    if (team.threads > 1 && omp_get_thread_num() == 0) saw_barrier = team.team_barrier != nullptr;
    for (int round = 1; round <= 200; ++round) {
      // Each thread writes its half of a, then reads all of a (the other half from the other
      // thread) into its half of b reversed: wrong unless the barrier orders the calls.
      m2d::exec_parallel(team, [&](const m2d::ThreadSplit& t, float*) {
        const m2d::IndexRange r = m2d::split_range(n, t);
        for (int64_t i = r.begin; i < r.end; ++i) a[size_t(i)] = round * n + i;
      });
      m2d::exec_parallel(team, [&](const m2d::ThreadSplit& t, float*) {
        const m2d::IndexRange r = m2d::split_range(n, t);
        for (int64_t i = r.begin; i < r.end; ++i) b[size_t(i)] = a[size_t(n - 1 - i)];
      });
      m2d::exec_parallel(team, [&](const m2d::ThreadSplit& t, float*) {
        (void)t;
      });
    }
  });
  CHECK(saw_barrier);
  for (int64_t i = 0; i < n; ++i) REQUIRE(b[size_t(i)] == 200 * n + (n - 1 - i));
}

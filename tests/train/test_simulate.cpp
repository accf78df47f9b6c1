// The synthetic semi-supervised benchmark on two seeds: co-ascent must not lose to
// supervised-only training by more than a point (the 10-seed table is in docs/benchmarks.md).
#include <doctest/doctest.h>

#include "train/simulate.h"

using namespace m2d::train;

TEST_CASE("simulate: co-ascent >= supervised - 1 point on seeds 1 and 2") {
  for (uint64_t seed : {1u, 2u}) {
    SimulationConfig c;
    c.coascent.train.threads = 1;
    const SimulationResult r = simulate(seed, c);
    MESSAGE("seed " << seed << ": " << r.to_json());
    CHECK(r.coascent_acc >= r.supervised_acc - 0.01);
    CHECK(r.rounds >= 1);
  }
}

TEST_CASE("simulate: same seed, same result") {
  SimulationConfig c;
  c.songs = 40;
  c.labelled_fraction = 0.1;
  c.coascent.rounds = 2;
  c.coascent.train.epochs = 3;
  const SimulationResult a = simulate(5, c), b = simulate(5, c);
  CHECK(a.to_json() == b.to_json());
}

#include <doctest/doctest.h>

#include "common/error.h"
#include "kernels/cpu_features.h"

TEST_SUITE("common") {
TEST_CASE("cpu features: scalar always runs, names round-trip") {
  CHECK(m2d::cpu_supports(m2d::Isa::scalar));
  for (m2d::Isa isa : {m2d::Isa::scalar, m2d::Isa::avx2, m2d::Isa::avx512})
    CHECK(m2d::parse_isa(m2d::isa_name(isa)) == isa);
  CHECK_THROWS_AS(m2d::parse_isa("sse9"), m2d::Error);
  MESSAGE("best ISA here: " << m2d::isa_name(m2d::best_isa()));
}
}

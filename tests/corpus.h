// Where the tests find their audio: the clips bundled in tests/data/corpus (always there; the
// list, sources and licences are in tests/data/README.md) and the optional full corpus of
// -DM2D_CORPUS_DIR, which the TEST_SUITE("corpus") cases need (cmake/M2dModule.cmake, CORPUS).
#pragma once

#include <string>

#include <doctest/doctest.h>

namespace m2d_test {

// The bundled clips: the same file names as the full corpus (<clip>.<audio>, <clip>.ref.npz
// reduced to the arrays the tests read, <clip>.ref.json, <clip>.gt.json, <clip>.melody.csv).
inline std::string data_corpus() { return M2D_TEST_DATA "/corpus"; }
inline std::string data_corpus(const std::string& file) { return data_corpus() + "/" + file; }

// The full corpus folder, or "" when the build was configured without it.
inline std::string full_corpus() { return M2D_CORPUS_DIR; }

}  // namespace m2d_test

// First statement of a TEST_SUITE("corpus") case: without the full corpus the case prints why it
// does not run (ctest's SKIP_REGULAR_EXPRESSION turns that line into a reported skip) and returns.
#define M2D_REQUIRE_CORPUS()                                                                            \
  do {                                                                                                  \
    if (m2d_test::full_corpus().empty()) {                                                              \
      MESSAGE("not run: the full corpus is not configured (cmake -DM2D_CORPUS_DIR=<corpus folder>)");  \
      return;                                                                                           \
    }                                                                                                   \
  } while (0)

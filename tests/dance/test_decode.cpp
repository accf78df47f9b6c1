#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "common/error.h"
#include "dance/decode.h"

using namespace m2d;

namespace {

std::vector<std::vector<float>> random_probs(std::mt19937& rng, int t, int k) {
  std::gamma_distribution<float> g(0.5f);
  std::vector<std::vector<float>> p(t, std::vector<float>(k));
  for (auto& row : p) {
    float s = 0;
    for (float& v : row) s += (v = g(rng) + 1e-4f);
    for (float& v : row) v /= s;
  }
  return p;
}

std::vector<float> random_transition(std::mt19937& rng, int k) {
  std::vector<std::vector<float>> rows = random_probs(rng, k, k);
  std::vector<float> m;
  for (auto& r : rows) m.insert(m.end(), r.begin(), r.end());
  return m;
}

// Every path, the best score (ties broken towards the lexicographically smallest path).
std::vector<int> brute_force(const std::vector<std::vector<float>>& p, const std::vector<float>& m, float lambda, bool no_repeat) {
  const int t = static_cast<int>(p.size()), k = static_cast<int>(p[0].size());
  std::vector<int> path(t, 0), best;
  double best_score = -INFINITY;
  while (true) {
    bool ok = true;
    for (int i = 1; i < t && no_repeat; ++i) ok &= path[i] != path[i - 1];
    if (ok) {
      const double s = sequence_score(p, m, lambda, path);
      if (s > best_score + 1e-12) best_score = s, best = path;
    }
    int i = t - 1;
    while (i >= 0 && ++path[i] == k) path[i--] = 0;
    if (i < 0) break;
  }
  return best;
}

std::vector<int> path_of(const std::vector<DecodedPhrase>& d) {
  std::vector<int> p;
  for (const auto& x : d) p.push_back(x.dance);
  return p;
}

}  // namespace

TEST_CASE("decode: Viterbi finds the brute-force optimum") {
  std::mt19937 rng(7);
  for (int k : {2, 3, 4}) {
    for (int t : {1, 2, 5}) {
      for (float lambda : {0.f, 1.f, 3.f}) {
        for (bool no_repeat : {false, true}) {
          for (int trial = 0; trial < 5; ++trial) {
            const auto p = random_probs(rng, t, k);
            const auto m = random_transition(rng, k);
            DecodeOptions o;
            o.lambda = lambda;
            o.forbid_repeats = no_repeat;
            const std::vector<int> got = path_of(decode_sequence(p, m, o));
            const std::vector<int> want = brute_force(p, m, lambda, no_repeat);
            CAPTURE(k); CAPTURE(t); CAPTURE(lambda); CAPTURE(no_repeat); CAPTURE(trial);
            CHECK(sequence_score(p, m, lambda, got) == doctest::Approx(sequence_score(p, m, lambda, want)).epsilon(1e-9));
            for (size_t i = 1; i < got.size() && no_repeat; ++i) CHECK(got[i] != got[i - 1]);
          }
        }
      }
    }
  }
}

TEST_CASE("decode: M changes the path, lambda 0 and greedy behave as documented") {
  // Two phrases; phrase 1 slightly prefers dance 0, but M strongly says 1 -> 1.
  const std::vector<std::vector<float>> p = {{0.1f, 0.9f}, {0.55f, 0.45f}};
  const std::vector<float> m = {0.5f, 0.5f, 0.05f, 0.95f};
  DecodeOptions o;
  CHECK(path_of(decode_sequence(p, m, o)) == std::vector<int>{1, 1});
  o.lambda = 0;
  CHECK(path_of(decode_sequence(p, m, o)) == std::vector<int>{1, 0});
  CHECK(path_of(decode_sequence(p, {}, DecodeOptions{})) == std::vector<int>{1, 0});  // no M = argmax
  o.lambda = 1;
  o.method = DecodeMethod::greedy;
  CHECK(path_of(decode_sequence(p, m, o)) == std::vector<int>{1, 1});
  o.forbid_repeats = true;
  CHECK(path_of(decode_sequence(p, m, o)) == std::vector<int>{1, 0});
}

TEST_CASE("decode: greedy can lose to Viterbi, never beats it") {
  // Phrase 0 slightly prefers 0, but from 0 the only likely continuation is improbable.
  const std::vector<std::vector<float>> p = {{0.51f, 0.49f}, {0.01f, 0.99f}};
  const std::vector<float> m = {0.99f, 0.01f, 0.01f, 0.99f};
  DecodeOptions g;
  g.method = DecodeMethod::greedy;
  const auto vg = path_of(decode_sequence(p, m, g));
  const auto vv = path_of(decode_sequence(p, m, DecodeOptions{}));
  CHECK(vg == std::vector<int>{0, 0});
  CHECK(vv == std::vector<int>{1, 1});
  CHECK(sequence_score(p, m, 1, vv) > sequence_score(p, m, 1, vg));
}

TEST_CASE("decode: top-k alternatives and probabilities") {
  const std::vector<std::vector<float>> p = {{0.1f, 0.5f, 0.15f, 0.25f}};
  DecodeOptions o;
  o.top_k = 3;
  const auto d = decode_sequence(p, {}, o);
  REQUIRE(d.size() == 1);
  CHECK(d[0].dance == 1);
  CHECK(d[0].probability == doctest::Approx(0.5));
  REQUIRE(d[0].alternatives.size() == 3);
  CHECK(d[0].alternatives[0].dance == 1);
  CHECK(d[0].alternatives[1].dance == 3);
  CHECK(d[0].alternatives[2].dance == 2);
  CHECK(d[0].alternatives[2].probability == doctest::Approx(0.15));
  o.top_k = 10;
  CHECK(decode_sequence(p, {}, o)[0].alternatives.size() == 4);
}

TEST_CASE("decode: bad input is an error") {
  DecodeOptions o;
  CHECK_THROWS_AS(decode_sequence({{0.5f, 0.5f}, {1.f}}, {}, o), Error);
  CHECK_THROWS_AS(decode_sequence({{0.5f, 0.5f}}, {1.f, 0.f, 0.f}, o), Error);
  o.forbid_repeats = true;
  CHECK_THROWS_AS(decode_sequence({{1.f}, {1.f}}, {}, o), Error);
  o = DecodeOptions{};
  o.lambda = -1;
  CHECK_THROWS_AS(decode_sequence({{1.f}}, {}, o), Error);
  CHECK(decode_sequence({}, {}, DecodeOptions{}).empty());
  CHECK_NOTHROW(validate_transition({0.5f, 0.5f, 0.f, 1.f}, 2, "m"));
  CHECK_THROWS_WITH(validate_transition({0.5f, 0.6f, 0.f, 1.f}, 2, "m"), doctest::Contains("row 0 sums to"));
  CHECK_THROWS_WITH(validate_transition({0.5f, 0.5f, -0.f - 1, 2.f}, 2, "m"), doctest::Contains("not a finite probability"));
  CHECK_THROWS_WITH(validate_transition({1.f}, 2, "m"), doctest::Contains("expected K x K = 4"));
  CHECK_THROWS_AS(parse_decode_method("beam"), Error);
}

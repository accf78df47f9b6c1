#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "common/error.h"
#include "phrase/phrase_cut.h"

namespace {

struct Lcg {
  uint64_t s;
  double next() { s = s * 6364136223846793005ull + 1442695040888963407ull; return (s >> 11) * (1.0 / 9007199254740992.0); }
};

// A song of n beats around `bpm` with tempo drift, and random boundaries, rests and long tones.
m2d::PhraseInput random_song(int n, double bpm, uint64_t seed, double event_rate) {
  Lcg r{seed};
  m2d::PhraseInput in;
  double t = 0.3 + r.next();
  for (int i = 0; i < n; ++i) {
    in.beat_times.push_back(t);
    in.beat_onset.push_back(static_cast<float>(r.next()));
    t += 60.0 / bpm * (0.9 + 0.2 * r.next());
  }
  in.duration = t + r.next();
  for (int i = 0; i < n; ++i) {
    const double bt = in.beat_times[i];
    if (r.next() < event_rate / 3) in.boundaries.push_back(bt + 0.05 * (r.next() - 0.5));
    if (r.next() < event_rate / 3) in.rests.push_back({bt + 0.02, bt + 0.4});
    if (r.next() < event_rate / 3) in.long_tones.push_back({bt - 1.0, bt - 0.01});
  }
  return in;
}

int nearest(const std::vector<double>& beats, double t) {
  int b = 0;
  for (int i = 1; i < static_cast<int>(beats.size()); ++i)
    if (std::abs(beats[i] - t) < std::abs(beats[b] - t)) b = i;
  return b;
}

void check_properties(const m2d::PhraseInput& in, const m2d::PhraseConfig& cfg, const std::vector<m2d::Phrase>& ph) {
  const int n = static_cast<int>(in.beat_times.size());
  REQUIRE(!ph.empty());
  CHECK(ph.front().start == 0.0);
  CHECK(ph.back().end == in.duration);
  CHECK(ph.front().first_beat == 0);
  CHECK(ph.back().end_beat == n);
  for (size_t i = 0; i < ph.size(); ++i) {
    CAPTURE(i);
    const m2d::Phrase& p = ph[i];
    CHECK(p.start < p.end + 1e-12);
    if (i > 0) {
      CHECK(p.start == ph[i - 1].end);          // no gap, no overlap
      CHECK(p.first_beat == ph[i - 1].end_beat);
      CHECK(p.start == in.beat_times[p.first_beat]);
    }
    const int len = p.end_beat - p.first_beat;
    if (n >= cfg.min_beats) {
      CHECK(len >= cfg.min_beats);
      CHECK(len <= cfg.max_beats);
    } else {
      CHECK(ph.size() == 1);
    }
    if (p.why == m2d::PhraseEnd::song_end) {
      CHECK(i + 1 == ph.size());
      continue;
    }
    REQUIRE(p.end_beat < n);
    // With bar lines an event moves to the nearest one, at most half a bar away.
    const int slack = cfg.beats_per_bar > 1 ? cfg.beats_per_bar / 2 : 0;
    auto near = [&](double t) { return std::abs(nearest(in.beat_times, t) - p.end_beat) <= slack; };
    bool justified = p.why == m2d::PhraseEnd::cap;
    if (p.why == m2d::PhraseEnd::boundary)
      for (double t : in.boundaries) justified |= near(t);
    if (p.why == m2d::PhraseEnd::rest)
      for (const auto& s : in.rests) justified |= near(s.start);
    if (p.why == m2d::PhraseEnd::long_tone)
      for (const auto& s : in.long_tones) justified |= near(s.end);
    CHECK(justified);
    if (p.why == m2d::PhraseEnd::cap) {
      // A cap is only taken when no event beat was a usable end inside [min, max].
      CHECK(len <= cfg.max_beats);
    }
  }
}

}  // namespace

TEST_SUITE("phrase") {
TEST_CASE("phrases: tile the song, 6-16 beats, every end justified, for many random songs") {
  for (int n : {0, 1, 5, 6, 7, 11, 12, 16, 17, 18, 21, 22, 40, 97, 300}) {
    for (double rate : {0.0, 0.1, 0.5, 1.0}) {
      for (uint64_t seed = 1; seed <= 5; ++seed) {
        CAPTURE(n); CAPTURE(rate); CAPTURE(seed);
        const m2d::PhraseInput in = random_song(n, 90 + 10 * seed, seed * 7919 + n, rate);
        for (int variant = 0; variant < 4; ++variant) {
          m2d::PhraseConfig cfg;
          cfg.cap_rule = variant % 2 ? m2d::CapRule::strongest_onset : m2d::CapRule::cap_beat;
          cfg.beats_per_bar = variant < 2 ? 4 : 0;
          CAPTURE(variant);
          const auto ph = m2d::cut_phrases(in, cfg);
          check_properties(in, cfg, ph);
          const auto again = m2d::cut_phrases(in, cfg);
          REQUIRE(again.size() == ph.size());
          for (size_t i = 0; i < ph.size(); ++i) {
            CHECK(again[i].end_beat == ph[i].end_beat);
            CHECK(again[i].why == ph[i].why);
          }
        }
      }
    }
  }
}

TEST_CASE("phrases: without events a long song is capped on the 8th beat") {
  const m2d::PhraseInput in = random_song(64, 120, 3, 0.0);
  const auto ph = m2d::cut_phrases(in, m2d::PhraseConfig{});
  REQUIRE(ph.size() == 7);  // 6 x 8 beats, then the 16 left fit in one phrase
  CHECK(ph.back().end_beat - ph.back().first_beat == 16);
  for (size_t i = 0; i + 1 < ph.size(); ++i) {
    CHECK(ph[i].end_beat - ph[i].first_beat == 8);
    CHECK(ph[i].why == m2d::PhraseEnd::cap);
  }
}

TEST_CASE("phrases: an event ends the phrase at the first beat after min_beats") {
  m2d::PhraseInput in = random_song(40, 120, 9, 0.0);
  in.boundaries = {in.beat_times[3], in.beat_times[7]};  // 3 is too early, 7 counts
  in.rests = {{in.beat_times[20] + 0.01, in.beat_times[21]}};
  in.long_tones = {{in.beat_times[24], in.beat_times[30] - 0.01}};
  m2d::PhraseConfig cfg;
  cfg.beats_per_bar = 0;  // any beat may end a phrase
  const auto ph = m2d::cut_phrases(in, cfg);
  REQUIRE(ph.size() == 4);
  CHECK(ph[0].end_beat == 7);
  CHECK(ph[0].why == m2d::PhraseEnd::boundary);
  CHECK(ph[1].end_beat == 20);
  CHECK(ph[1].why == m2d::PhraseEnd::rest);
  CHECK(ph[2].end_beat == 30);
  CHECK(ph[2].why == m2d::PhraseEnd::long_tone);
  CHECK(ph[3].why == m2d::PhraseEnd::song_end);
}

TEST_CASE("phrases: with bars, events move to the nearest bar line and phrases start on bar lines") {
  m2d::PhraseInput in = random_song(40, 120, 11, 0.0);
  in.boundaries = {in.beat_times[7]};                    // -> bar line 8
  in.rests = {{in.beat_times[17] + 0.01, in.beat_times[18]}};  // -> 16
  in.long_tones = {{in.beat_times[20], in.beat_times[26]}};    // 26 is 2 from 24 and 28: the later, 28
  m2d::PhraseConfig cfg;
  cfg.bar_phase = 0;
  const auto ph = m2d::cut_phrases(in, cfg);
  REQUIRE(ph.size() == 4);
  CHECK(ph[0].end_beat == 8);
  CHECK(ph[0].why == m2d::PhraseEnd::boundary);
  CHECK(ph[1].end_beat == 16);
  CHECK(ph[1].why == m2d::PhraseEnd::rest);
  CHECK(ph[2].end_beat == 28);
  CHECK(ph[2].why == m2d::PhraseEnd::long_tone);
  CHECK(ph[3].end_beat == 40);
  cfg.bar_phase = 2;  // bar lines at 2, 6, 10, ...: the first phrase ends on one
  const auto shifted = m2d::cut_phrases(random_song(40, 120, 11, 0.0), cfg);
  for (size_t i = 1; i < shifted.size(); ++i) CHECK((shifted[i].first_beat - 2) % 4 == 0);
}

TEST_CASE("phrases: options are validated by name") {
  m2d::PhraseConfig cfg;
  cfg.min_beats = 0;
  CHECK_THROWS_WITH_AS(m2d::cut_phrases({}, cfg), doctest::Contains("min_beats"), m2d::Error);
  cfg = {};
  cfg.max_beats = 8;
  CHECK_THROWS_WITH_AS(m2d::cut_phrases({}, cfg), doctest::Contains("max_beats"), m2d::Error);
  cfg = {};
  m2d::PhraseInput in;
  in.beat_times = {1.0, 0.5};
  in.duration = 2;
  CHECK_THROWS_WITH_AS(m2d::cut_phrases(in, cfg), doctest::Contains("not after"), m2d::Error);
}
}

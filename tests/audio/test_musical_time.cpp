// m2d's beat tracker, downbeats and meter (audio/beat_tracker.h, audio/downbeat.h) and phrases in
// bars (phrase/song.h) on synthetic click-and-chord songs generated here: 2/4, 3/4, 4/4 and 6/8,
// with and without a pickup, whose beats and bar lines are known exactly.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "audio/beat_tracker.h"
#include "common/error.h"
#include "phrase/song.h"

namespace {

constexpr int kRate = 22050;
constexpr double kPi = 3.14159265358979323846;

struct Song {
  std::vector<float> y;
  std::vector<double> beats;   // s
  std::vector<int> positions;  // 1..meter
  int meter = 4;
};

// Beats every `period` s; bar lines every `meter` beats after `pickup` beats. Downbeat: a low
// drum (decaying 55 Hz sine) and a new chord (sustained triad through a 4-chord progression);
// other beats: a click; 6/8 (`sub` = 3) also clicks the two eighths between beats.
Song make_song(int meter, int pickup, double period, double seconds, int sub = 1, unsigned seed = 1) {
  Song s;
  s.meter = meter;
  const int64_t n = static_cast<int64_t>(seconds * kRate);
  s.y.assign(static_cast<size_t>(n), 0.f);
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.f, 1.f);
  auto add = [&](double t0, double dur, auto&& f) {
    const int64_t a = static_cast<int64_t>(t0 * kRate), b = std::min<int64_t>(n, a + static_cast<int64_t>(dur * kRate));
    for (int64_t i = std::max<int64_t>(0, a); i < b; ++i) s.y[i] += f(static_cast<double>(i - a) / kRate);
  };
  const double roots[4] = {220.0, 174.61, 261.63, 196.0};  // A F C G
  const double t_first = 0.25;
  for (int k = 0;; ++k) {
    const double t = t_first + k * period;
    if (t > seconds - 0.5) break;
    const int pos = ((k - pickup) % meter + meter) % meter + 1;
    s.beats.push_back(t);
    s.positions.push_back(pos);
    if (pos == 1) {
      add(t, 0.25, [](double u) { return static_cast<float>(0.9 * std::sin(2 * kPi * 55 * u) * std::exp(-u * 18)); });
      const int bar = (k - pickup) / meter;
      const double r = roots[bar % 4];
      add(t, meter * period, [r](double u) {
        double v = 0;
        for (double m : {1.0, 1.26, 1.5}) v += std::sin(2 * kPi * r * m * u);
        return static_cast<float>(0.08 * v * std::exp(-u * 0.8));
      });
    }
    add(t, 0.03, [&](double u) { return 0.5f * noise(rng) * static_cast<float>(std::exp(-u * 150)); });
    for (int j = 1; j < sub; ++j)
      add(t + j * period / sub, 0.02, [&](double u) { return 0.2f * noise(rng) * static_cast<float>(std::exp(-u * 200)); });
  }
  return s;
}

m2d::AnalysisResult analyze(const Song& s, int threads, bool network = true) {
  m2d::AnalysisConfig c;
  c.beat_tracker = m2d::BeatTracker::m2d;
  c.m2d_beat.network = network;
  c.threads = threads;
  return m2d::analyze_samples(s.y, c);
}

// Every tracked beat within 35 ms of a true one, with that beat's bar position; at most two true
// beats missed (at the ends).
void check_bars(const Song& s, const m2d::AnalysisResult& r) {
  REQUIRE(r.bars.meter == s.meter);
  REQUIRE(r.bars.positions.size() == r.beats.times.size());
  CHECK(r.beats.times.size() + 2 >= s.beats.size());
  for (size_t i = 0; i < r.beats.times.size(); ++i) {
    size_t best = 0;
    for (size_t k = 1; k < s.beats.size(); ++k)
      if (std::abs(s.beats[k] - r.beats.times[i]) < std::abs(s.beats[best] - r.beats.times[i])) best = k;
    CAPTURE(i);
    CAPTURE(r.beats.times[i]);
    CHECK(std::abs(s.beats[best] - r.beats.times[i]) < 0.035);
    CHECK(r.bars.positions[i] == s.positions[best]);
  }
  size_t downs = 0;
  for (size_t i = 0; i < r.beats.times.size(); ++i) downs += r.bars.positions[i] == 1;
  CHECK(r.bars.downbeats.size() == downs);
  CHECK(r.bars.confidence > 0);
}

bool sanitized() { return std::getenv("M2D_SANITIZED") != nullptr; }

}  // namespace

TEST_SUITE("audio") {
TEST_CASE("musical time: click-and-chord songs give their beats, meter and downbeats") {
  // 14 s and 24 s: on the 14 s 6/8 song with a pickup the onset-envelope tracker took the 3/4
  // reading (two eighths a beat, docs/beats.md); the beat network counts it right.
  struct Case { const char* name; int meter, pickup; double period; int sub; };
  for (const double seconds : {14.0, 24.0})
  for (const Case& k : {Case{"2/4", 2, 0, 0.5, 1}, Case{"2/4 pickup", 2, 1, 0.45, 1}, Case{"3/4", 3, 0, 0.5, 1},
                        Case{"3/4 pickup", 3, 2, 0.42, 1}, Case{"4/4", 4, 0, 0.5, 1}, Case{"4/4 pickup", 4, 1, 0.55, 1},
                        Case{"6/8", 2, 0, 0.6, 3}, Case{"6/8 pickup", 2, 1, 0.66, 3}}) {
    const std::string name = k.name;
    CAPTURE(name);
    CAPTURE(seconds);
    const Song s = make_song(k.meter, k.pickup, k.period, seconds, k.sub);
    const m2d::AnalysisResult r = analyze(s, 2);
    CHECK(r.beats.bpm == doctest::Approx(60.0 / k.period).epsilon(0.03));
    check_bars(s, r);
    const nlohmann::json j = m2d::analysis_json(r);
    REQUIRE(j["tempo_confidence"].is_number());
    CHECK(j["tempo_confidence"].get<double>() > 0);
    CHECK(j["tempo_confidence"].get<double>() <= 1);
    if (j["tempo_alternative"].is_number())
      CHECK(std::abs(j["tempo_alternative"].get<double>() / r.beats.bpm - 1) >= 0.04);  // another level
  }
}

TEST_CASE("musical time: the network tracker's beats reach the first and the last beat") {
  // The dynamic programme alone stops a beat or two short of either end (its trim, as librosa's,
  // drops the last strong beat); the tracker continues its grid while the activation holds beats.
  struct Case { const char* name; int meter, pickup; double period; int sub; };
  for (const Case& k : {Case{"3/4", 3, 0, 0.5, 1}, Case{"4/4 pickup", 4, 1, 0.55, 1}, Case{"6/8", 2, 0, 0.6, 3}}) {
    const std::string name = k.name;
    CAPTURE(name);
    const Song s = make_song(k.meter, k.pickup, k.period, 24.0, k.sub);
    const m2d::AnalysisResult r = analyze(s, 2);
    REQUIRE(r.beats.times.size() >= 2);
    CHECK(std::abs(r.beats.times.front() - s.beats.front()) < 0.035);
    CHECK(std::abs(r.beats.times.back() - s.beats.back()) < 0.035);
    CHECK(r.beats.times.size() == s.beats.size());
  }
  // ... and no further: silence before and after the music holds no beat.
  Song s = make_song(4, 0, 0.5, 16.0);
  const size_t lead = 3 * kRate;
  s.y.insert(s.y.begin(), lead, 0.f);
  s.y.resize(s.y.size() + 5 * kRate, 0.f);
  for (double& t : s.beats) t += 3.0;
  const m2d::AnalysisResult r = analyze(s, 2);
  REQUIRE(r.beats.times.size() >= 2);
  CHECK(std::abs(r.beats.times.front() - s.beats.front()) < 0.035);
  CHECK(std::abs(r.beats.times.back() - s.beats.back()) < 0.035);
}

TEST_CASE("musical time: the level choice's confidence is its softmax over one level's candidates") {
  CHECK(m2d::tempo_level_confidence({}).probability == 0);
  std::vector<m2d::TempoCandidate> k(4);
  k[0].bpm = 60, k[0].score = 0.5;
  k[1].bpm = 120, k[1].score = 2.0, k[1].chosen = true;
  k[2].bpm = 122, k[2].score = 1.0;  // within 4 %: the same level found twice
  k[3].bpm = 240, k[3].score = 1.5;
  const m2d::TempoLevelConfidence c = m2d::tempo_level_confidence(k);
  const double w0 = std::exp(0.5), w1 = std::exp(2.0), w2 = std::exp(1.0), w3 = std::exp(1.5);
  CHECK(c.probability == doctest::Approx((w1 + w2) / (w0 + w1 + w2 + w3)));
  CHECK(c.alternative_bpm == 240);
  for (m2d::TempoCandidate& x : k) x.chosen = false;
  CHECK(m2d::tempo_level_confidence(k).probability == 0);
  k.resize(1);
  k[0].chosen = true;
  const m2d::TempoLevelConfidence alone = m2d::tempo_level_confidence(k);
  CHECK(alone.probability == doctest::Approx(1.0));
  CHECK(alone.alternative_bpm == 0);
}

TEST_CASE("musical time: without the beat network the onset-envelope tracker gives the same on 24 s songs") {
  struct Case { const char* name; int meter, pickup; double period; int sub; };
  for (const Case& k : {Case{"2/4 pickup", 2, 1, 0.45, 1}, Case{"3/4", 3, 0, 0.5, 1}, Case{"4/4 pickup", 4, 1, 0.55, 1},
                        Case{"6/8 pickup", 2, 1, 0.66, 3}}) {
    const std::string name = k.name;
    CAPTURE(name);
    const Song s = make_song(k.meter, k.pickup, k.period, 24, k.sub);
    const m2d::AnalysisResult r = analyze(s, 2, false);
    CHECK(r.activation.beat.empty());
    CHECK(r.beats.bpm == doctest::Approx(60.0 / k.period).epsilon(0.03));
    check_bars(s, r);
    const nlohmann::json j = m2d::analysis_json(r);
    CHECK(j["tempo_confidence"].is_null());  // the envelope's hand-set rules have no probability
  }
}

TEST_CASE("musical time: phrases in bars tile the song, start on downbeats, same for every run and thread count") {
  const double seconds = sanitized() ? 20 : 40;
  for (int meter : {3, 4}) {
    CAPTURE(meter);
    const Song s = make_song(meter, 1, 0.5, seconds);
    std::vector<std::vector<m2d::Phrase>> runs;
    for (int threads : {1, 2, 1}) {
      const m2d::AnalysisResult r = analyze(s, threads);
      const m2d::SongPhrases sp = m2d::analyze_phrases(r, m2d::SongConfig{}, threads);
      runs.push_back(sp.phrases);
      const auto& ph = sp.phrases;
      REQUIRE(ph.size() >= 2);
      CHECK(ph.front().start == 0.0);
      CHECK(ph.back().end == r.duration);
      REQUIRE(sp.beat_positions.size() == r.beats.times.size());
      for (size_t i = 0; i < ph.size(); ++i) {
        CAPTURE(i);
        if (i > 0) CHECK(ph[i].start == ph[i - 1].end);
        const int len = ph[i].end_beat - ph[i].first_beat;
        CHECK(len >= 6);
        CHECK(len <= 16);
        if (i > 0) CHECK(sp.beat_positions[ph[i].first_beat] == 1);  // every phrase after the pickup starts on "one"
        if (i > 0 && i + 1 < ph.size()) CHECK(len % meter == 0);     // whole bars
      }
    }
    for (size_t k = 1; k < runs.size(); ++k) {
      REQUIRE(runs[k].size() == runs[0].size());
      for (size_t i = 0; i < runs[0].size(); ++i) {
        CHECK(runs[k][i].first_beat == runs[0][i].first_beat);
        CHECK(runs[k][i].end_beat == runs[0][i].end_beat);
        CHECK(runs[k][i].start == runs[0][i].start);
        CHECK(runs[k][i].end == runs[0][i].end);
      }
    }
  }
}

TEST_CASE("musical time: the librosa path is untouched (beats, fixed 4-beat grid, no bar fields)") {
  const Song s = make_song(3, 1, 0.5, sanitized() ? 16 : 30);
  m2d::AnalysisConfig c;  // the library default is librosa's tracker
  CHECK(c.beat_tracker == m2d::BeatTracker::librosa);
  const m2d::AnalysisResult r = m2d::analyze_samples(s.y, c);
  m2d::BeatConfig bc = c.beat;
  const m2d::BeatResult direct = m2d::beat_track(r.onset, bc);
  CHECK(r.beats.frames == direct.frames);
  CHECK(r.beats.bpm == direct.bpm);
  CHECK(r.bars.meter == 0);
  const nlohmann::json j = m2d::analysis_json(r);
  for (const char* key : {"beat_tracker", "downbeats", "beat_positions", "meter", "meter_confidence", "tempo_confidence",
                          "tempo_alternative"})
    CHECK(!j.contains(key));
  const m2d::SongPhrases sp = m2d::analyze_phrases(r, m2d::SongConfig{}, 1);
  CHECK(sp.beat_positions.empty());
  m2d::PhraseInput in;
  in.beat_times = r.beats.times;
  in.duration = r.duration;
  for (int64_t f : r.beats.frames) in.beat_onset.push_back(r.onset[f]);
  for (size_t i = 1; i < sp.fragments.size(); ++i) in.boundaries.push_back(sp.fragments[i].start);
  in.rests = sp.rests;
  in.long_tones = sp.long_tones;
  const std::vector<m2d::Phrase> legacy = m2d::cut_phrases(in, m2d::PhraseConfig{});
  REQUIRE(legacy.size() == sp.phrases.size());
  for (size_t i = 0; i < legacy.size(); ++i) CHECK(legacy[i].first_beat == sp.phrases[i].first_beat);
  const nlohmann::json pj = m2d::phrases_json(sp);
  CHECK(!pj["phrases"][0].contains("bars"));
}

TEST_CASE("musical time: a 3-3-2 rhythm over a steady beat is tracked at the beat, not at its dotted quarter") {
  // 104 BPM, 16 sixteenths a bar: strong accents on sixteenths 0, 6 and 12 (the 3-3-2 of a
  // syncopated lead, two dotted quarters and a quarter) over weaker onsets on every beat and a
  // faint hi-hat on the eighths: the 2/3-tempo level lands on two of the three accents but does
  // not repeat at its own multiples, the beat does.
  m2d::MusicalBeatConfig c;
  c.librosa_centered = false;
  const double fps = 22050.0 / 512, sixteenth = fps * 60 / 104 / 4;
  const int n = static_cast<int>(30 * fps);
  std::vector<float> onset(n, 0.f);
  for (int k = 0;; ++k) {
    const int f = static_cast<int>(std::lround(8 + k * sixteenth));
    if (f >= n) break;
    const int pos = k % 16;
    float v = pos % 2 == 0 ? 0.15f : 0.f;
    if (pos % 4 == 0) v = 0.5f;
    if (pos == 0 || pos == 6 || pos == 12) v = 1.f;
    onset[f] = std::max(onset[f], v);
  }
  const m2d::BeatResult r = m2d::track_beats_m2d(onset, c);
  CHECK(r.bpm == doctest::Approx(104).epsilon(0.03));
}

TEST_CASE("musical time: a switch of the beat grid by half a beat is undone, a tempo change is not") {
  using m2d::repair_half_beat_switches;
  // `n` beats `period` s apart from `t0` s.
  auto grid = [](int n, double t0, double period) {
    std::vector<double> t;
    for (int i = 0; i < n; ++i) t.push_back(t0 + i * period);
    return t;
  };
  // Beats [from, to) moved by `by` s.
  auto shifted = [](std::vector<double> t, size_t from, size_t to, double by) {
    for (size_t i = from; i < to && i < t.size(); ++i) t[i] += by;
    return t;
  };
  auto same = [](const std::vector<double>& a, const std::vector<double>& b, double tol) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
      if (std::abs(a[i] - b[i]) > tol) return false;
    return true;
  };
  const std::vector<double> steady = grid(60, 0.2, 0.5);
  // The network on the off-beat for the last 20 beats (the switch spread over two intervals, as
  // tracked: 0.6 and 0.65 s): the first 40 beats' grid is kept and continued.
  std::vector<double> late = shifted(steady, 40, 60, 0.25);
  late[40] = late[39] + 0.6;
  {
    const std::vector<double> r = repair_half_beat_switches(late);
    CAPTURE(r.size());
    CHECK(same(r, steady, 1e-9));
  }
  // ... for the first 15 beats: the later grid is kept and stepped back over them.
  {
    const std::vector<double> early = shifted(steady, 0, 15, -0.25);
    const std::vector<double> r = repair_half_beat_switches(early);
    CHECK(same(r, steady, 1e-9));
  }
  // ... for 12 beats in the middle, moved a quarter beat at a time (two switches).
  {
    std::vector<double> mid = steady;
    mid[20] += 0.125;
    for (size_t i = 21; i < 33; ++i) mid[i] += 0.25;
    mid[33] += 0.125;
    const std::vector<double> r = repair_half_beat_switches(mid);
    CHECK(same(r, steady, 1e-9));
  }
  // Not switches: a steady grid, a step from 120 to 100 BPM, a ritardando, jitter, a short song.
  CHECK(repair_half_beat_switches(steady) == steady);
  std::vector<double> step = grid(30, 0.2, 0.5);
  for (int i = 0; i < 30; ++i) step.push_back(step.back() + 0.6);
  CHECK(repair_half_beat_switches(step) == step);
  std::vector<double> ritardando = grid(40, 0.2, 0.5);
  for (double gap = 0.55; gap < 1.2; gap *= 1.12) ritardando.push_back(ritardando.back() + gap);
  CHECK(repair_half_beat_switches(ritardando) == ritardando);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> wobble(-0.05, 0.05);
  std::vector<double> jitter = steady;
  for (double& t : jitter) t += wobble(rng);
  CHECK(repair_half_beat_switches(jitter) == jitter);
  const std::vector<double> short_song = shifted(grid(9, 0.2, 0.5), 5, 9, 0.25);
  CHECK(repair_half_beat_switches(short_song) == short_song);
}

TEST_CASE("musical time: bad settings are named") {
  m2d::MusicalBeatConfig b;
  b.min_bpm = 200;
  b.max_bpm = 100;
  CHECK_THROWS_WITH_AS(m2d::validate(b), doctest::Contains("tempo range"), m2d::Error);
  m2d::MeterConfig m;
  m.weight_harmonic = m.weight_low = m.weight_accent = 0;
  CHECK_THROWS_WITH_AS(m2d::validate(m), doctest::Contains("cue weights"), m2d::Error);
  CHECK_THROWS_AS(m2d::parse_beat_tracker("madmom"), m2d::Error);
  // Too few beats: no meter, no downbeats.
  const m2d::BarResult few = m2d::track_bars(m2d::Matrix{128, 10, std::vector<float>(1280, 1.f)}, std::vector<float>(10, 0.f),
                                             {1, 3, 5}, {0.1, 0.2, 0.3});
  CHECK(few.meter == 0);
  CHECK(few.downbeats.empty());
  // Silence: no beats.
  const m2d::BeatResult none = m2d::track_beats_m2d(std::vector<float>(500, 0.f));
  CHECK(none.times.empty());
}
}

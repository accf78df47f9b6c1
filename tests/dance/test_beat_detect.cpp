#include <doctest/doctest.h>

#include <random>

#include "common/error.h"
#include "dance/beat_detect.h"
#include "dance/motion.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

std::vector<float> to_2d(const std::vector<float>& p3) {
  Motion m;
  m.joints = 13;
  m.frames = static_cast<int>(p3.size() / 39);
  m.positions = p3;
  return project_2d(m);
}

}  // namespace

TEST_CASE("dance beats: a synthetic motion with known, uneven beats") {
  // Beats speeding up from 0.6 s to 0.4 s apart, then steady: the detector must find each.
  std::vector<double> beats;
  double t = 0.5, gap = 0.6;
  while (t < 9.5) {
    beats.push_back(t);
    t += gap;
    gap = std::max(0.4, gap - 0.02);
  }
  for (float fps : {30.f, 60.f}) {
    CAPTURE(fps);
    const std::vector<float> s = to_2d(m2d_test::swing_clip(beats, 10.0, fps));
    const std::vector<double> found = detect_dance_beats(s.data(), static_cast<int>(s.size() / 26), 13, fps, DanceBeatConfig{});
    // The first and last beats start and end a rest; smoothing moves those two by up to 2
    // frames at 30 fps, the stops between swings by less than one.
    const BeatMetrics m = beat_metrics(found, beats, 0.07);
    CAPTURE(found.size());
    CHECK(m.beat_hit_rate >= 0.95);
    CHECK(m.beat_coverage == doctest::Approx(1.0).epsilon(0.1));
    CHECK(m.beat_align_score > 0.9);
  }
}

TEST_CASE("dance beats: robust to pose jitter, quiet on stillness") {
  std::vector<double> beats;
  for (double t = 0.5; t < 8; t += 0.5) beats.push_back(t);
  const float fps = 60;
  std::vector<float> s = to_2d(m2d_test::swing_clip(beats, 8.5, fps));
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 0.005f);  // 0.5% of body height
  for (float& v : s) v += noise(rng);
  const std::vector<double> found = detect_dance_beats(s.data(), static_cast<int>(s.size() / 26), 13, fps, DanceBeatConfig{});
  const BeatMetrics m = beat_metrics(found, beats, 0.1);
  CHECK(m.beat_hit_rate >= 0.85);
  CHECK(m.beat_coverage > 0.8);
  CHECK(m.beat_coverage < 1.3);

  std::vector<float> still(600 * 26, 0.5f);
  CHECK(detect_dance_beats(still.data(), 600, 13, fps, DanceBeatConfig{}).empty());
  CHECK(detect_dance_beats(still.data(), 3, 13, fps, DanceBeatConfig{}).empty());
  CHECK_THROWS_AS(detect_dance_beats(still.data(), 600, 13, 0.f, DanceBeatConfig{}), Error);
}

TEST_CASE("beat metrics: coverage, hit rate and the AIST++ beat-align score") {
  const std::vector<double> music = {1, 2, 3, 4};
  const std::vector<double> dance = {1.05, 2.5, 3.0};
  const BeatMetrics m = beat_metrics(dance, music, 0.1, 0.05);
  CHECK(m.dance_beats == 3);
  CHECK(m.music_beats == 4);
  CHECK(m.beat_coverage == doctest::Approx(0.75));
  CHECK(m.beat_hit_rate == doctest::Approx(2.0 / 3));
  // Music beat 1: d 0.05 -> e^-0.5; 2: d 0.5 -> ~0; 3: d 0 -> 1; 4: d 1 -> ~0.
  CHECK(m.beat_align_score == doctest::Approx((std::exp(-0.5) + std::exp(-50.0) + 1 + std::exp(-200.0)) / 4));
  const BeatMetrics none = beat_metrics({}, music);
  CHECK(none.beat_coverage == 0);
  CHECK(none.beat_hit_rate == 0);
  CHECK(none.beat_align_score == 0);
}

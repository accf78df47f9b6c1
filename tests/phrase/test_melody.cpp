#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "audio/melody.h"
#include "audio/melody_kernels.h"
#include "common/error.h"

namespace {

constexpr int kSr = 22050;

// A harmonic tone (5 partials, 1/h) of f0 Hz over [t0, t1) added into y.
void add_tone(std::vector<float>& y, double f0, double t0, double t1, double gain) {
  for (int64_t i = static_cast<int64_t>(t0 * kSr); i < static_cast<int64_t>(t1 * kSr) && i < static_cast<int64_t>(y.size()); ++i)
    for (int h = 1; h <= 5; ++h) y[i] += static_cast<float>(gain / h * std::sin(2 * M_PI * f0 * h * i / kSr));
}

double cents(double a, double b) { return 1200 * std::abs(std::log2(a / b)); }

}  // namespace

TEST_SUITE("phrase") {
TEST_CASE("melody: two tones and silences: pitch, voicing, rests and long tones") {
  std::vector<float> y(static_cast<size_t>(3.0 * kSr), 0.f);
  add_tone(y, 440.0, 0.0, 1.0, 0.3);
  add_tone(y, 659.26, 1.5, 2.5, 0.3);
  const m2d::MelodyExtractor ex(m2d::MelodyConfig{});
  const m2d::Melody m = ex.compute(y.data(), static_cast<int64_t>(y.size()), 1);
  REQUIRE(m.f0_hz.size() == y.size() / 256 + 1);
  int tone = 0, tone_ok = 0, quiet = 0, quiet_ok = 0;
  for (size_t k = 0; k < m.f0_hz.size(); ++k) {
    const double t = m.time(k);
    const bool in_a = t > 0.1 && t < 0.9, in_b = t > 1.6 && t < 2.4;
    if (in_a || in_b) {
      ++tone;
      tone_ok += m.voiced[k] && cents(m.f0_hz[k], in_a ? 440.0 : 659.26) < 50;
    } else if ((t > 1.1 && t < 1.4) || t > 2.6) {
      ++quiet;
      quiet_ok += !m.voiced[k];
    }
  }
  CHECK(tone_ok >= 0.95 * tone);
  CHECK(quiet_ok == quiet);

  const std::vector<m2d::TimeSpan> rests = m2d::melody_rests(m, 0.2);
  bool gap_found = false;
  for (const auto& r : rests) gap_found |= r.start < 1.1 && r.end > 1.4;
  CHECK(gap_found);
  std::vector<double> beats;
  for (double t = 0; t < 3.0; t += 0.5) beats.push_back(t);
  const std::vector<m2d::TimeSpan> tones = m2d::melody_long_tones(m, beats, 50);
  REQUIRE(tones.size() >= 2);
  CHECK(tones[0].end - tones[0].start >= 0.5);
  for (const auto& l : tones) CHECK(l.end - l.start >= 0.5 - 1e-9);
}

TEST_CASE("melody: the predominant line is found over a quieter bass") {
  std::vector<float> y(static_cast<size_t>(2.0 * kSr), 0.f);
  add_tone(y, 523.25, 0.0, 2.0, 0.3);
  add_tone(y, 98.0, 0.0, 2.0, 0.12);
  const m2d::Melody m = m2d::MelodyExtractor(m2d::MelodyConfig{}).compute(y.data(), static_cast<int64_t>(y.size()), 2);
  int n = 0, ok = 0;
  for (size_t k = 0; k < m.f0_hz.size(); ++k)
    if (m.time(k) > 0.2 && m.time(k) < 1.8) { ++n; ok += cents(m.f0_hz[k], 523.25) < 50; }
  CHECK(ok >= 0.95 * n);
}

TEST_CASE("melody: identical for every thread count; silence is unvoiced") {
  std::vector<float> y(static_cast<size_t>(4.0 * kSr), 0.f);
  for (int i = 0; i < 8; ++i) add_tone(y, 220.0 * std::pow(2.0, i / 12.0), 0.5 * i, 0.5 * i + 0.4, 0.2);
  add_tone(y, 110.0, 0.0, 4.0, 0.05);
  const m2d::MelodyExtractor ex(m2d::MelodyConfig{});
  const m2d::Melody a = ex.compute(y.data(), static_cast<int64_t>(y.size()), 1);
  for (int threads : {2, 3, 7}) {
    const m2d::Melody b = ex.compute(y.data(), static_cast<int64_t>(y.size()), threads);
    CHECK(a.f0_hz == b.f0_hz);
    CHECK(a.voiced == b.voiced);
  }
  std::vector<float> silence(kSr, 0.f);
  const m2d::Melody s = ex.compute(silence.data(), static_cast<int64_t>(silence.size()), 2);
  for (uint8_t v : s.voiced) CHECK(v == 0);
  CHECK(m2d::melody_rests(s, 0.2).size() == 1);
  const m2d::Melody e = ex.compute(nullptr, 0, 1);
  CHECK(e.f0_hz.size() == 1);
}

TEST_CASE("melody: bad options name the field") {
  m2d::MelodyConfig c;
  c.fmax = 100;
  CHECK_THROWS_WITH_AS(m2d::MelodyExtractor{c}, doctest::Contains("fmax"), m2d::Error);
  c = {};
  c.hop_length = 0;
  CHECK_THROWS_WITH_AS(m2d::MelodyExtractor{c}, doctest::Contains("hop_length"), m2d::Error);
  c = {};
  c.harmonic_weight = 1.5f;
  CHECK_THROWS_WITH_AS(m2d::MelodyExtractor{c}, doctest::Contains("harmonic_weight"), m2d::Error);
}
}

TEST_CASE("melody: the spectrum step is bit for bit its one-bin-at-a-time reference") {
  std::mt19937 rng(26);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> e(-140, 60);
  const float specials[] = {0.f, -0.f, 1e-42f, -3e-39f, std::numeric_limits<float>::min(), 1.8e19f, -3e38f,
                            std::numeric_limits<float>::infinity(), 1.f, -1.f};
  for (int n : {1, 3, 4, 5, 8, 13, 1025}) {
    std::vector<float> spec(2 * size_t(n));
    for (size_t i = 0; i < spec.size(); ++i)
      spec[i] = i % 7 == 3 ? specials[(i / 7) % (sizeof(specials) / sizeof(specials[0]))] : std::ldexp(u(rng), e(rng));
    std::vector<float> pw(n, -7.f), mag(n, -7.f), pw_ref(n, -9.f), mag_ref(n, -9.f);
    m2d::melody_power_magnitude(spec.data(), n, pw.data(), mag.data());
    m2d::melody_power_magnitude_ref(spec.data(), n, pw_ref.data(), mag_ref.data());
    CAPTURE(n);
    CHECK(std::memcmp(pw.data(), pw_ref.data(), sizeof(float) * size_t(n)) == 0);
    CHECK(std::memcmp(mag.data(), mag_ref.data(), sizeof(float) * size_t(n)) == 0);
  }
}

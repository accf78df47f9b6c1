// Synthetic signals with known answers: a 440 Hz sine, a 120 BPM click train, silence; the
// resampler against analytic sines, streamed against whole-signal.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "audio/analysis.h"
#include "audio/beat.h"
#include "audio/db.h"
#include "audio/mel.h"
#include "audio/onset.h"
#include "audio/resample.h"
#include "common/error.h"

namespace {

std::vector<float> sine(double hz, double sr, double seconds, double amp = 0.5) {
  std::vector<float> y(static_cast<size_t>(seconds * sr));
  for (size_t i = 0; i < y.size(); ++i) y[i] = static_cast<float>(amp * std::sin(2 * M_PI * hz * i / sr));
  return y;
}

// Short decaying 2 kHz bursts every `period` seconds, starting at `first`.
std::vector<float> clicks(double period, double first, double seconds, int sr = 22050) {
  std::vector<float> y(static_cast<size_t>(seconds * sr), 0.f);
  for (double t = first; t < seconds; t += period) {
    const size_t s = static_cast<size_t>(t * sr);
    for (size_t i = 0; i < 400 && s + i < y.size(); ++i)
      y[s + i] += static_cast<float>(0.8 * std::exp(-static_cast<double>(i) / 60.0) * std::sin(2 * M_PI * 2000.0 * i / sr));
  }
  return y;
}

}  // namespace

TEST_SUITE("audio") {
TEST_CASE("mel: a 440 Hz sine peaks in the band whose centre is nearest 440 Hz") {
  const std::vector<float> y = sine(440.0, 22050, 2.0);
  m2d::MelSpectrogram mel(m2d::MelConfig{});
  const m2d::Matrix s = mel.compute(y.data(), static_cast<int64_t>(y.size()), 2);
  CHECK(s.rows == 128);
  CHECK(s.cols == 1 + static_cast<int64_t>(y.size()) / 512);
  const std::vector<double> edges = m2d::mel_frequencies(130, 0, 11025, false);
  int expected = 0;
  for (int m = 0; m < 128; ++m)
    if (std::fabs(edges[m + 1] - 440) < std::fabs(edges[expected + 1] - 440)) expected = m;
  const int64_t t = s.cols / 2;
  int best = 0;
  for (int m = 0; m < 128; ++m)
    if (s.at(m, t) > s.at(best, t)) best = m;
  CHECK(best == expected);
  // Parseval with the Slaney area normalisation: the peak band holds most of the energy.
  double total = 0;
  for (int m = 0; m < 128; ++m) total += s.at(m, t);
  CHECK(s.at(best, t) + s.at(best - 1, t) + s.at(best + 1, t) > 0.99 * total);
}

TEST_CASE("mel: filter bank is librosa's Slaney bank (edges, triangle peaks, area norm)") {
  m2d::MelSpectrogram mel(m2d::MelConfig{});
  const m2d::Matrix fb = mel.filter_bank();
  CHECK(fb.rows == 128);
  CHECK(fb.cols == 1025);
  const std::vector<double> f = m2d::mel_frequencies(130, 0, 11025, false);
  CHECK(f.front() == 0.0);
  CHECK(f.back() == doctest::Approx(11025.0));
  CHECK(f[15] == doctest::Approx(15 * (m2d::mel_frequencies(130, 0, 11025, false)[1])));  // linear below 1 kHz
  for (int m = 0; m < 128; ++m) {
    // Each triangle's integral over frequency is 1 (Slaney norm 2/(f[m+2]-f[m]) * height 1).
    double area = 0;
    for (int k = 0; k < 1025; ++k) area += fb.at(m, k) * (22050.0 / 2048);
    CAPTURE(m);
    if (f[m + 2] - f[m] > 4 * 22050.0 / 2048) CHECK(area == doctest::Approx(1.0).epsilon(0.05));
  }
}

TEST_CASE("power_to_db: ref=max puts the maximum at 0 dB and floors at -top_db") {
  m2d::Matrix s;
  s.rows = 1;
  s.cols = 4;
  s.data = {1e-12f, 1e-3f, 0.5f, 2.f};
  const m2d::Matrix d = m2d::power_to_db(s);
  CHECK(d.data[3] == doctest::Approx(0.0));
  CHECK(d.data[2] == doctest::Approx(10 * std::log10(0.25)).epsilon(1e-5));
  CHECK(d.data[1] == doctest::Approx(10 * std::log10(0.5e-3)).epsilon(1e-5));
  CHECK(d.data[0] == doctest::Approx(-80.0));
  m2d::DbConfig bad;
  bad.amin = 0;
  CHECK_THROWS_AS(m2d::power_to_db(s, bad), m2d::Error);
}

TEST_CASE("beats: a 120 BPM click train gives ~120 BPM and beats on the clicks") {
  const double period = 0.5, first = 0.25;
  m2d::AnalysisConfig cfg;
  m2d::AnalysisResult r = m2d::analyze_samples(clicks(period, first, 20.0), cfg);
  // The tempogram's lag grid near 120 BPM is 123.05 (21 frames) / 117.45 (22 frames).
  CHECK(r.beats.bpm > 115.0);
  CHECK(r.beats.bpm < 125.0);
  REQUIRE(r.beats.times.size() >= 30);
  for (size_t i = 1; i < r.beats.frames.size(); ++i) {
    const int64_t gap = r.beats.frames[i] - r.beats.frames[i - 1];
    CHECK(gap >= 20);
    CHECK(gap <= 23);
  }
  // librosa's onset peak sits ~1-2 frames after the click; every beat is within 70 ms of one.
  for (double t : r.beats.times) {
    const double k = std::round((t - first) / period);
    CHECK(std::fabs(t - (first + k * period)) < 0.07);
  }
  CHECK(r.onset[0] == 0.f);
  CHECK(r.onset[1] == 0.f);
  CHECK(r.onset[2] == 0.f);
}

TEST_CASE("beats: silence gives tempo 0 and no beats, and no crash") {
  m2d::AnalysisResult r = m2d::analyze_samples(std::vector<float>(44100, 0.f));
  CHECK(r.beats.bpm == 0.0);
  CHECK(r.beats.frames.empty());
  CHECK(r.beats.localscore.empty());
  for (float v : r.onset) CHECK(v == 0.f);
  for (float v : r.mel_db.data) CHECK(std::fabs(v) < 1e-4f);
}

TEST_CASE("beats: a given bpm skips the tempo estimate") {
  m2d::BeatConfig bc;
  bc.bpm = 120;
  m2d::AnalysisConfig cfg;
  cfg.beat = bc;
  m2d::AnalysisResult r = m2d::analyze_samples(clicks(0.5, 0.25, 10.0), cfg);
  CHECK(r.beats.bpm == 120.0);
  CHECK(r.beats.period == 22);  // round(60 * 22050/512 / 120) = round(21.53)
  CHECK(r.beats.tempogram_mean.empty());
  CHECK(!r.beats.frames.empty());
}

TEST_CASE("resample: kaiser_best reproduces a band-limited sine at 44.1k->22.05k, 48k, 96k, 8k") {
  for (int sr_in : {44100, 48000, 96000, 8000, 32000}) {
    CAPTURE(sr_in);
    const double hz = 1000.0;
    const std::vector<float> x = sine(hz, sr_in, 1.0);
    m2d::ResamplerConfig rc;
    rc.sample_rate_in = sr_in;
    rc.sample_rate_out = 22050;
    const std::vector<float> y = m2d::resample(x.data(), x.size(), rc);
    CHECK(y.size() == x.size() * 22050 / static_cast<size_t>(sr_in));
    double err = 0;
    for (size_t i = y.size() / 4; i < 3 * y.size() / 4; ++i)
      err = std::max(err, std::fabs(y[i] - 0.5 * std::sin(2 * M_PI * hz * i / 22050.0)));
    CHECK(err < 2e-4);
  }
}

TEST_CASE("resample: streamed in uneven chunks equals the whole signal at once") {
  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> x(50000);
  for (float& v : x) v = u(rng);
  for (int sr_in : {44100, 48000, 96000, 8000}) {
    CAPTURE(sr_in);
    m2d::ResamplerConfig rc;
    rc.sample_rate_in = sr_in;
    rc.threads = 2;
    const std::vector<float> whole = m2d::resample(x.data(), x.size(), rc);
    m2d::Resampler r(rc);
    std::vector<float> streamed;
    size_t at = 0, step = 1;
    while (at < x.size()) {
      const size_t n = std::min(step, x.size() - at);
      r.push(x.data() + at, n, streamed);
      at += n;
      step = step * 3 + 7;
    }
    r.finish(streamed);
    REQUIRE(streamed.size() == whole.size());
    CHECK(std::equal(streamed.begin(), streamed.end(), whole.begin()));
  }
}

TEST_CASE("resample: soxr option gives the same length and a close signal") {
  const std::vector<float> x = sine(1000.0, 44100, 1.0);
  m2d::ResamplerConfig rc;
  rc.kind = m2d::ResamplerKind::soxr;
  const std::vector<float> y = m2d::resample(x.data(), x.size(), rc);
  CHECK(y.size() == x.size() / 2);
  double err = 0;
  for (size_t i = y.size() / 4; i < 3 * y.size() / 4; ++i)
    err = std::max(err, std::fabs(y[i] - 0.5 * std::sin(2 * M_PI * 1000.0 * i / 22050.0)));
  CHECK(err < 1e-3);
}

TEST_CASE("resample: an irregular ratio (no small period) takes the direct path and still works") {
  const std::vector<float> x = sine(1000.0, 44101, 0.3);
  m2d::ResamplerConfig rc;
  rc.sample_rate_in = 44101;
  const std::vector<float> y = m2d::resample(x.data(), x.size(), rc);
  CHECK(y.size() == x.size() * 22050 / 44101);
  double err = 0;
  for (size_t i = y.size() / 4; i < 3 * y.size() / 4; ++i)
    err = std::max(err, std::fabs(y[i] - 0.5 * std::sin(2 * M_PI * 1000.0 * (i * 44101.0 / 22050.0) / 44101.0)));
  CHECK(err < 2e-4);
}
}

#include "audio/resample_kernels.h"
#include "kernels/cpu_features.h"

TEST_SUITE("audio") {
TEST_CASE("resample: every dot-product variant matches the reference at tile edges") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> a(1000), b(1000);
  for (float& v : a) v = u(rng);
  for (float& v : b) v = u(rng);
#if M2D_HAS_AVX2
  if (!m2d::cpu_supports(m2d::Isa::avx2)) {
    MESSAGE("skipped dot_f32_avx2: CPU lacks AVX2");
    return;
  }
  for (size_t n : {size_t(0), size_t(1), size_t(7), size_t(8), size_t(9), size_t(31), size_t(32), size_t(33),
                   size_t(199), size_t(200), size_t(436), size_t(1000)}) {
    CAPTURE(n);
    double exact = 0, mag = 0;
    for (size_t i = 0; i < n; ++i) exact += static_cast<double>(a[i]) * b[i], mag += std::fabs(a[i] * b[i]);
    const float ref = m2d::detail::dot_f32_ref(a.data(), b.data(), n);
    const float avx = m2d::detail::dot_f32_avx2(a.data(), b.data(), n);
    CHECK(std::fabs(ref - exact) <= 1e-6 * (mag + 1));
    CHECK(std::fabs(avx - exact) <= 1e-6 * (mag + 1));
  }
#else
  MESSAGE("skipped dot_f32_avx2: not compiled");
#endif
}
}

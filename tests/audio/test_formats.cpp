// Every codec the issue names, as Debian's libsndfile writes and reads them, through the whole
// front end; and concurrent analyses (FFTW plans are shared process-wide state).
#include <doctest/doctest.h>

#include <sndfile.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "audio/analysis.h"
#include "audio/mel.h"
#include "common/error.h"

namespace {

// 440 Hz tone with a click every 0.5 s, stereo.
std::vector<float> test_signal(int sr, double seconds) {
  const size_t n = static_cast<size_t>(seconds * sr);
  std::vector<float> x(2 * n);
  for (size_t i = 0; i < n; ++i) {
    double v = 0.3 * std::sin(2 * M_PI * 440.0 * i / sr);
    const double t = std::fmod(static_cast<double>(i) / sr, 0.5);
    if (t < 0.01) v += 0.5 * std::exp(-t * 400.0) * std::sin(2 * M_PI * 3000.0 * i / sr);
    x[2 * i] = x[2 * i + 1] = static_cast<float>(v);
  }
  return x;
}

bool write(const std::string& path, int format, int sr, const std::vector<float>& x) {
  SF_INFO info{};
  info.samplerate = sr;
  info.channels = 2;
  info.format = format;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (!f) return false;
  sf_writef_float(f, x.data(), static_cast<sf_count_t>(x.size() / 2));
  sf_close(f);
  return true;
}

}  // namespace

TEST_SUITE("audio") {
TEST_CASE("formats: WAV, FLAC, Ogg Vorbis, Opus and MP3 decode, resample and analyse") {
  struct Case { const char* ext; int format; int sr; };
  const Case cases[] = {
      {"wav", SF_FORMAT_WAV | SF_FORMAT_PCM_16, 44100},     {"flac", SF_FORMAT_FLAC | SF_FORMAT_PCM_24, 96000},
      {"ogg", SF_FORMAT_OGG | SF_FORMAT_VORBIS, 44100},     {"opus", SF_FORMAT_OGG | SF_FORMAT_OPUS, 48000},
      {"mp3", SF_FORMAT_MPEG | SF_FORMAT_MPEG_LAYER_III, 44100}, {"wav", SF_FORMAT_WAV | SF_FORMAT_FLOAT, 22050},
  };
  const std::vector<double> edges = m2d::mel_frequencies(130, 0, 11025, false);
  int band440 = 0;
  for (int m = 0; m < 128; ++m)
    if (std::fabs(edges[m + 1] - 440) < std::fabs(edges[band440 + 1] - 440)) band440 = m;
  for (const Case& c : cases) {
    const std::string path = "/tmp/m2d_test_formats_" + std::to_string(getpid()) + "." + c.ext;
    CAPTURE(path);
    if (!write(path, c.format, c.sr, test_signal(c.sr, 6.0))) {
      MESSAGE("libsndfile here cannot write " << c.ext << "; skipped");
      continue;
    }
    const m2d::AnalysisResult r = m2d::analyze_file(path);
    CHECK(r.native.sample_rate == c.sr);
    CHECK(r.native.channels == 2);
    CHECK(r.sample_rate == 22050);
    CHECK(r.resampled == (c.sr != 22050));
    CHECK(r.duration == doctest::Approx(6.0).epsilon(0.02));  // codecs may pad or trim a little
    const int64_t t = r.mel.cols / 2;
    int best = 0;
    for (int m = 0; m < 128; ++m)
      if (r.mel.at(m, t) > r.mel.at(best, t)) best = m;
    CHECK(std::abs(best - band440) <= 1);
    CHECK(r.beats.bpm == doctest::Approx(120.0).epsilon(0.05));
    CHECK(r.beats.frames.size() >= 6);
    std::remove(path.c_str());
  }
}

TEST_CASE("threads: concurrent analyses give the same results as one at a time") {
  std::vector<float> mono(22050 * 8);
  const std::vector<float> st = test_signal(22050, 8.0);
  for (size_t i = 0; i < mono.size(); ++i) mono[i] = st[2 * i];
  m2d::AnalysisConfig cfg;
  cfg.threads = 1;
  const m2d::AnalysisResult ref = m2d::analyze_samples(mono, cfg);
  std::vector<m2d::AnalysisResult> out(4);
  std::vector<std::thread> workers;
  for (size_t k = 0; k < out.size(); ++k) {
    workers.emplace_back([&, k] {
      m2d::AnalysisConfig c = cfg;
      c.mel.n_fft = k % 2 ? 2048 : 1024;  // different sizes: plans made concurrently
      c.threads = 1 + static_cast<int>(k % 2);
      out[k] = m2d::analyze_samples(mono, c);
    });
  }
  for (auto& w : workers) w.join();
  for (size_t k = 1; k < out.size(); k += 2) {
    CHECK(out[k].mel.data == ref.mel.data);
    CHECK(out[k].beats.frames == ref.beats.frames);
  }
  CHECK(out[0].mel.data == out[2].mel.data);
}
}

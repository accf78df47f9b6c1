// Bad input gets an m2d::Error naming the file and what is wrong; never a crash.
#include <doctest/doctest.h>

#include <sndfile.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "audio/mel.h"
#include "common/atomic_file.h"
#include "common/error.h"

namespace {

std::string tmp_path(const std::string& name) {
  return "/tmp/m2d_test_audio_" + std::to_string(getpid()) + "_" + name;
}

void write_wav(const std::string& path, const std::vector<float>& x, int sr, int channels, int format) {
  SF_INFO info{};
  info.samplerate = sr;
  info.channels = channels;
  info.format = format;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  REQUIRE(f != nullptr);
  if (!x.empty()) sf_writef_float(f, x.data(), static_cast<sf_count_t>(x.size() / channels));
  sf_close(f);
}

m2d::Error expect_error(const std::string& path) {
  try {
    m2d::analyze_file(path);
  } catch (const m2d::Error& e) {
    CHECK(std::string(e.what()).find(path) != std::string::npos);
    return e;
  }
  FAIL("no error for " << path);
  return m2d::Error(m2d::Status::internal, "");
}

}  // namespace

TEST_SUITE("audio") {
TEST_CASE("errors: a missing file is an io_error naming it") {
  const m2d::Error e = expect_error("/nonexistent/dir/song.flac");
  CHECK(e.status() == m2d::Status::io_error);
}

TEST_CASE("errors: a file that is not audio is a bad_file") {
  const std::string p = tmp_path("garbage.wav");
  m2d::write_file_atomic(p, std::string(4096, 'x'));
  const m2d::Error e = expect_error(p);
  CHECK(e.status() == m2d::Status::bad_file);
  std::remove(p.c_str());
}

TEST_CASE("errors: zero frames is a bad_file that says so") {
  const std::string p = tmp_path("empty.wav");
  write_wav(p, {}, 44100, 2, SF_FORMAT_WAV | SF_FORMAT_PCM_16);
  const m2d::Error e = expect_error(p);
  CHECK(e.status() == m2d::Status::bad_file);
  CHECK(std::string(e.what()).find("no audio frames") != std::string::npos);
  std::remove(p.c_str());
}

TEST_CASE("errors: a NaN sample is rejected with its index") {
  const std::string p = tmp_path("nan.wav");
  std::vector<float> x(2000, 0.1f);
  x[2 * 777 + 1] = NAN;  // frame 777, right channel
  write_wav(p, x, 22050, 2, SF_FORMAT_WAV | SF_FORMAT_FLOAT);
  const m2d::Error e = expect_error(p);
  CHECK(e.status() == m2d::Status::bad_file);
  CHECK(std::string(e.what()).find("sample 777") != std::string::npos);
  std::remove(p.c_str());
}

TEST_CASE("errors: an absurd sample rate is refused") {
  const std::string p = tmp_path("rate.wav");
  write_wav(p, std::vector<float>(1000, 0.f), 100, 1, SF_FORMAT_WAV | SF_FORMAT_PCM_16);
  const m2d::Error e = expect_error(p);
  CHECK(e.status() == m2d::Status::bad_file);
  CHECK(std::string(e.what()).find("sample rate 100 Hz") != std::string::npos);
  std::remove(p.c_str());
}

TEST_CASE("errors: one frame at 96 kHz is too short to resample, a clear error") {
  const std::string p = tmp_path("one.wav");
  write_wav(p, std::vector<float>(2, 0.5f), 96000, 2, SF_FORMAT_WAV | SF_FORMAT_PCM_16);
  const m2d::Error e = expect_error(p);
  CHECK(e.status() == m2d::Status::bad_file);
  CHECK(std::string(e.what()).find("too few to resample") != std::string::npos);
  std::remove(p.c_str());
}

TEST_CASE("errors: very short audio still analyses (one frame, no beats)") {
  const std::string p = tmp_path("short.wav");
  write_wav(p, std::vector<float>(100, 0.25f), 22050, 1, SF_FORMAT_WAV | SF_FORMAT_PCM_16);
  const m2d::AnalysisResult r = m2d::analyze_file(p);
  CHECK(r.mel.cols == 1);
  CHECK(r.beats.frames.empty());
  std::remove(p.c_str());
}

TEST_CASE("errors: truncated and bit-flipped FLAC files fail cleanly or decode, never crash") {
  const std::string src = M2D_TEST_DATA "/corpus/edge_hires_96k.flac";
  const std::string bytes = m2d::read_file(src);
  const std::string p = tmp_path("cut.flac");
  for (size_t cut : {size_t(0), size_t(4), size_t(42), size_t(100), size_t(5000), bytes.size() / 2}) {
    CAPTURE(cut);
    m2d::write_file_atomic(p, bytes.substr(0, cut));
    try {
      m2d::analyze_file(p);
    } catch (const m2d::Error& e) {
      CHECK(std::string(e.what()).find(p) != std::string::npos);
    }
  }
  for (size_t at : {size_t(8), size_t(50), size_t(3000), bytes.size() / 3}) {
    CAPTURE(at);
    std::string flipped = bytes;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x5a);
    m2d::write_file_atomic(p, flipped);
    try {
      m2d::analyze_file(p);
    } catch (const m2d::Error& e) {
      CHECK(std::string(e.what()).find(p) != std::string::npos);
    }
  }
  std::remove(p.c_str());
}

TEST_CASE("errors: bad configs name the field and the rule") {
  m2d::MelConfig mc;
  mc.n_mels = 0;
  try {
    m2d::MelSpectrogram m(mc);
    FAIL("accepted n_mels = 0");
  } catch (const m2d::Error& e) {
    CHECK(e.status() == m2d::Status::bad_argument);
    CHECK(std::string(e.what()) == "mel: n_mels = 0 is not within (0, n_fft/2]");
  }
  mc = {};
  mc.fmax = 20000;
  CHECK_THROWS_AS(m2d::MelSpectrogram{mc}, m2d::Error);
  mc = {};
  mc.hop_length = 0;
  CHECK_THROWS_AS(m2d::MelSpectrogram{mc}, m2d::Error);
  m2d::AnalysisConfig ac;
  ac.threads = 0;
  CHECK_THROWS_AS(m2d::validate(ac), m2d::Error);
  ac = {};
  ac.beat.tightness = -1;
  CHECK_THROWS_AS(m2d::validate(ac), m2d::Error);
  CHECK_THROWS_AS(m2d::parse_resampler("sinc"), m2d::Error);
}
}

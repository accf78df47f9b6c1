// Audio that lies about itself: a file whose header promises more frames than it holds is read as
// far as it goes, with a warning naming the file (AudioDecoder::warnings, AnalysisResult's
// native.warnings, the analysis JSON's "warnings"). The files are made here: written whole with
// libsndfile, then cut.
#include <doctest/doctest.h>
#include <sndfile.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "audio/decode.h"
#include "common/atomic_file.h"
#include "common/error.h"

namespace {

std::string temp_path(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "m2d-test-truncated";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// `seconds` of a 440 Hz tone with clicks every 0.5 s (a pulse for the beat tracker), mono.
void write_song(const std::string& path, int format, double seconds, int sr = 22050) {
  std::vector<float> x(static_cast<size_t>(seconds * sr));
  for (size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / sr;
    const double beat = std::fmod(t, 0.5);
    x[i] = static_cast<float>(0.3 * std::sin(2 * M_PI * 440 * t) + (beat < 0.02 ? 0.6 * std::exp(-beat * 200) : 0));
  }
  SF_INFO info{};
  info.samplerate = sr;
  info.channels = 1;
  info.format = format;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  REQUIRE_MESSAGE(f, sf_strerror(nullptr));
  REQUIRE(sf_writef_float(f, x.data(), static_cast<sf_count_t>(x.size())) == static_cast<sf_count_t>(x.size()));
  sf_close(f);
}

// The first `keep` of the file's bytes, as another file.
std::string cut(const std::string& path, double keep, const std::string& name) {
  const std::string bytes = m2d::read_file(path);
  const std::string out = temp_path(name);
  m2d::write_file_atomic(out, bytes.substr(0, static_cast<size_t>(bytes.size() * keep)));
  return out;
}

// `seconds` of song in `format`, then its first half as half.<ext>.
std::string half_song(int format, double seconds, const std::string& ext) {
  const std::string whole = temp_path("whole." + ext);
  write_song(whole, format, seconds);
  return cut(whole, 0.5, "half." + ext);
}

int64_t decode_all(m2d::AudioDecoder& dec) {
  std::vector<float> buf(4096);
  while (dec.read(buf.data(), buf.size()) > 0) {
  }
  return dec.frames_read();
}

}  // namespace

TEST_CASE("truncated audio: an intact file has no warnings") {
  for (const int format : {SF_FORMAT_WAV | SF_FORMAT_PCM_16, SF_FORMAT_FLAC | SF_FORMAT_PCM_16, SF_FORMAT_OGG | SF_FORMAT_VORBIS}) {
    CAPTURE(format);
    const std::string p = temp_path("whole." + std::to_string(format));
    write_song(p, format, 6);
    m2d::AudioDecoder dec(p);
    CHECK(decode_all(dec) > 0);
    CHECK(dec.warnings().empty());
    const m2d::AnalysisResult r = m2d::analyze_file(p);
    CHECK(r.native.warnings.empty());
    CHECK(m2d::analysis_json(r)["warnings"].empty());
  }
}

TEST_CASE("truncated audio: WAV whose data chunk promises twice what is there") {
  const std::string p = half_song(SF_FORMAT_WAV | SF_FORMAT_PCM_16, 8, "wav");
  m2d::AudioDecoder dec(p);
  const int64_t got = decode_all(dec);
  CHECK(got == doctest::Approx(4 * 22050).epsilon(0.01));
  REQUIRE(dec.warnings().size() == 1);
  const std::string w = dec.warnings()[0];
  CAPTURE(w);
  CHECK(w.rfind(p + ": truncated: the header promises 176400 frames (8.000 s), the file holds " + std::to_string(got), 0) == 0);
  CHECK(w.find("read as far as it goes") != std::string::npos);
  // The analysis keeps what is there and names the file (by its name: outputs carry no folder).
  const m2d::AnalysisResult r = m2d::analyze_file(p);
  CHECK(r.duration == doctest::Approx(static_cast<double>(got) / 22050));
  REQUIRE(r.native.warnings.size() == 1);
  CHECK(r.native.warnings[0].rfind("half.wav: truncated: the header promises 176400 frames", 0) == 0);
  CHECK(m2d::analysis_json(r)["warnings"][0] == r.native.warnings[0]);
  CHECK(r.beats.times.size() > 4);
}

TEST_CASE("truncated audio: FLAC cut in the middle is decoded up to the cut") {
  const std::string p = half_song(SF_FORMAT_FLAC | SF_FORMAT_PCM_16, 8, "flac");
  m2d::AudioDecoder dec(p);
  const int64_t got = decode_all(dec);
  CHECK(got > 22050);
  CHECK(got < 8 * 22050);
  REQUIRE(dec.warnings().size() == 1);
  CAPTURE(dec.warnings()[0]);
  CHECK(dec.warnings()[0].find(p + ": truncated") == 0);
  CHECK(dec.warnings()[0].find("176400") != std::string::npos);
  const m2d::AnalysisResult r = m2d::analyze_file(p);
  CHECK(r.native.warnings.size() == 1);
  CHECK(r.duration > 1);
}

TEST_CASE("truncated audio: Ogg Vorbis without its last pages") {
  const std::string p = half_song(SF_FORMAT_OGG | SF_FORMAT_VORBIS, 20, "ogg");
  m2d::AudioDecoder dec(p);
  CHECK(dec.info().frames == 0);  // unknown, not libsndfile's SF_COUNT_MAX
  const int64_t got = decode_all(dec);
  CHECK(got > 22050);
  CHECK(got < 20 * 22050);
  REQUIRE(dec.warnings().size() == 1);
  CAPTURE(dec.warnings()[0]);
  CHECK(dec.warnings()[0].find(p + ": truncated: the Ogg stream has no final page") == 0);
  const m2d::AnalysisResult r = m2d::analyze_file(p);
  CHECK(r.native.warnings.size() == 1);
  CHECK(m2d::analysis_json(r)["native"]["frames"] == 0);
}

TEST_CASE("truncated audio: a file cut inside its header is still an error, not a warning") {
  const std::string whole = temp_path("whole2.wav");
  write_song(whole, SF_FORMAT_WAV | SF_FORMAT_PCM_16, 1);
  const std::string p = cut(whole, 30.0 / m2d::read_file(whole).size(), "head.wav");
  CHECK_THROWS_AS(m2d::analyze_file(p), m2d::Error);
}

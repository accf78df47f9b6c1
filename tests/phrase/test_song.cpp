#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "audio/analysis.h"
#include "phrase/song.h"
#include "tests/phrase/fixture.h"

TEST_SUITE("phrase") {
TEST_CASE("song: phrases of a corpus clip are the same for every thread count and tile the song") {
  const std::string path = m2d_test::corpus("midi_say_what.flac");
  std::vector<std::vector<m2d::Phrase>> runs;
  std::vector<std::vector<float>> tensors;
  m2d::SongConfig cfg;
  for (int threads : {1, 2, 1, 3}) {
    m2d::AnalysisConfig ac;
    ac.threads = threads;
    const m2d::AnalysisResult r = m2d::analyze_file(path, ac);
    const m2d::SongPhrases s = m2d::analyze_phrases(r, cfg, threads);
    runs.push_back(s.phrases);
    tensors.push_back(m2d::song_phrase_tensors(r, s, cfg.tensor));
    if (runs.size() == 1) {
      const auto& ph = s.phrases;
      REQUIRE(ph.size() >= 3);
      CHECK(ph.front().start == 0.0);
      CHECK(ph.back().end == doctest::Approx(r.duration));
      for (size_t i = 0; i < ph.size(); ++i) {
        CAPTURE(i);
        if (i > 0) CHECK(ph[i].start == ph[i - 1].end);
        CHECK(ph[i].end_beat - ph[i].first_beat >= 6);
        CHECK(ph[i].end_beat - ph[i].first_beat <= 16);
      }
      CHECK(s.fragments.front().start == 0.0);
      CHECK(s.fragments.back().end == doctest::Approx(r.duration));
      CHECK(s.segmentation.n_types == 5);
      CHECK(tensors[0].size() == ph.size() * 128u * 128u);
      const nlohmann::json j = m2d::phrases_json(s);
      for (const char* key : {"melody", "rests", "long_tones", "fragments", "phrases"}) CHECK(j.contains(key));
      CHECK(j["phrases"].size() == ph.size());
      CHECK(j["melody"]["f0_hz"].size() == s.melody.f0_hz.size());
      CHECK(j["phrases"][0].contains("end_reason"));
    }
  }
  for (size_t k = 1; k < runs.size(); ++k) {
    REQUIRE(runs[k].size() == runs[0].size());
    for (size_t i = 0; i < runs[0].size(); ++i) {
      CHECK(runs[k][i].first_beat == runs[0][i].first_beat);
      CHECK(runs[k][i].end_beat == runs[0][i].end_beat);
      CHECK(runs[k][i].why == runs[0][i].why);
    }
    CHECK(tensors[k] == tensors[0]);
  }
}

TEST_CASE("song: silence and a half-second clip still give one phrase each") {
  for (const char* clip : {"edge_silence_2s.wav", "edge_short_0p5s.wav"}) {
    CAPTURE(clip);
    const m2d::AnalysisResult r = m2d::analyze_file(m2d_test::corpus(clip));
    const m2d::SongPhrases s = m2d::analyze_phrases(r, m2d::SongConfig{}, 2);
    REQUIRE(s.phrases.size() == 1);
    CHECK(s.phrases[0].start == 0.0);
    CHECK(s.phrases[0].end == doctest::Approx(r.duration));
    CHECK(m2d::song_phrase_tensors(r, s, m2d::PhraseTensorConfig{}).size() == 128u * 128u);
  }
}
}

// The corpus as judge: melody against the MIDI ground truth with mir_eval as the metric oracle,
// and phrase starts against the true downbeats, on the bundled clips and (suite "corpus") on the
// six MIDI renders of the full corpus. bench/phrase_metrics.py prints the full tables; this
// guards the figures of docs/benchmarks.md.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "audio/analysis.h"
#include "common/atomic_file.h"
#include "phrase/song.h"
#include "tests/phrase/fixture.h"

namespace {

// Melody overall accuracy (mean over `clips`, mir_eval) and the share of phrase starts within
// 70 ms of a true downbeat, for clips of `dir` with MIDI ground truth.
void check_clips(const std::string& dir, const std::vector<std::string>& clips, double min_share, double min_oa) {
  std::string script = "import numpy as np, mir_eval, warnings\nwarnings.simplefilter('ignore')\noa = []\n";
  int hits = 0, starts = 0;
  for (const std::string& clip : clips) {
    CAPTURE(clip);
    const m2d::AnalysisResult r = m2d::analyze_file(dir + "/" + clip + ".flac");
    const m2d::SongPhrases s = m2d::analyze_phrases(r, m2d::SongConfig{}, 2);
    std::string csv;
    for (size_t k = 0; k < s.melody.f0_hz.size(); ++k) {
      char line[64];
      std::snprintf(line, sizeof line, "%.6f,%.4f\n", s.melody.time(k),
                    s.melody.voiced[k] ? s.melody.f0_hz[k] : -s.melody.f0_hz[k]);
      csv += line;
    }
    const std::string est = "phrase_melody_" + clip + ".csv";
    m2d::write_file_atomic(est, csv);
    script += "g = np.loadtxt('" + dir + "/" + clip + ".melody.csv', delimiter=',', skiprows=1)\n"
              "e = np.loadtxt('" + est + "', delimiter=',')\n"
              "oa.append(mir_eval.melody.evaluate(g[:, 0], g[:, 1], e[:, 0], e[:, 1])['Overall Accuracy'])\n";

    std::ifstream f(dir + "/" + clip + ".gt.json");
    const nlohmann::json gt = nlohmann::json::parse(f);
    const std::vector<double> downs = gt["downbeats"].get<std::vector<double>>();
    for (size_t i = 1; i < s.phrases.size(); ++i) {
      double best = 1e9;
      for (double d : downs) best = std::min(best, std::abs(d - s.phrases[i].start));
      hits += best <= 0.07;
      ++starts;
    }
  }
  const double share = static_cast<double>(hits) / starts;
  MESSAGE("phrase starts within 70 ms of a downbeat: " << hits << " of " << starts << " = " << share);
  CHECK(share > min_share);
  script += "print('melody OA per clip', np.round(oa, 3), 'mean', np.mean(oa))\n"
            "raise SystemExit(0 if np.mean(oa) >= " + std::to_string(min_oa) + " else 1)\n";
  m2d::write_file_atomic("phrase_melody_eval.py", script);
  CHECK(std::system((std::string(M2D_PYTHON) + " phrase_melody_eval.py").c_str()) == 0);
}

}  // namespace

TEST_SUITE("phrase") {
TEST_CASE("corpus: melody and phrase starts on the bundled MIDI render") {
  // The bundled edge_hires_96k has ground truth too, but 6 s are too short a melody to judge
  // (overall accuracy 0.13); midi_say_what scores 0.405.
  check_clips(m2d_test::data_corpus(), {"midi_say_what"}, 0.5, 0.35);
}
}

TEST_SUITE("corpus") {
TEST_CASE("corpus: melody overall accuracy and phrase starts on downbeats, six MIDI renders") {
  M2D_REQUIRE_CORPUS();
  // Essentia's PredominantPitchMelodia (defaults) scores 0.299 on these six clips.
  check_clips(m2d_test::full_corpus(),
              {"midi_city_blues", "midi_freedoom_shawn3", "midi_keep_on_rolling", "midi_no_work_song", "midi_say_what",
               "midi_ultimate_run"},
              0.5, 0.35);
}
}

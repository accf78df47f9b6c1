// Corpus clips against their librosa 0.9.2 fixtures (.ref.npz): the clips bundled in
// tests/data/corpus always, every clip of the full corpus (-DM2D_CORPUS_DIR) in the "corpus"
// suite. The bars: mel dB (ref=max) median |err| <= 0.01 dB and p99 <= 0.1 dB over bins above -60 dB;
// onset Pearson r >= 0.999; tempo within 1%; >= 95% of librosa's beats matched within one frame
// and counts within 2. Also the decoded/resampled samples and the intermediates (tempogram mean,
// beat local and cumulative score). Per-clip numbers are printed with MESSAGE, and for clips with MIDI ground truth the beat F-measure (+-70 ms) of m2d and of the fixture.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "audio/analysis.h"
#include "npz.h"
#include "tests/corpus.h"

namespace fs = std::filesystem;

namespace {

std::string audio_of(const std::string& dir, const std::string& clip) {
  for (const char* ext : {".wav", ".flac", ".ogg", ".opus", ".mp3"}) {
    const std::string p = dir + "/" + clip + ext;
    if (fs::exists(p)) return p;
  }
  return "";
}

// The clips of `dir` that have both audio and a fixture (the bundled folder holds fixtures of a
// few clips without their audio, for the segmentation tests).
std::vector<std::string> clips(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    const std::string suffix = ".ref.npz";
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      const std::string clip = name.substr(0, name.size() - suffix.size());
      if (!audio_of(dir, clip).empty()) out.push_back(clip);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

double percentile(std::vector<double> v, double q) {  // numpy's default (linear)
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q / 100.0 * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - lo);
}

double pearson(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
  ma /= a.size();
  mb /= b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// Beat F-measure with a +-tol window, one-to-one matching (greedy in time order, which is
// optimal for points on a line with a symmetric window). No trimming of the first 5 s.
double f_measure(const std::vector<double>& ref, const std::vector<double>& est, double tol = 0.07) {
  if (ref.empty() || est.empty()) return 0;
  size_t i = 0, j = 0, hits = 0;
  while (i < ref.size() && j < est.size()) {
    if (std::fabs(ref[i] - est[j]) <= tol) {
      ++hits, ++i, ++j;
    } else if (est[j] < ref[i]) {
      ++j;
    } else {
      ++i;
    }
  }
  const double p = static_cast<double>(hits) / est.size(), r = static_cast<double>(hits) / ref.size();
  return p + r > 0 ? 2 * p * r / (p + r) : 0;
}

double max_abs_diff(const float* a, const float* b, size_t n) {
  double m = 0;
  for (size_t i = 0; i < n; ++i) m = std::max(m, static_cast<double>(std::fabs(a[i] - b[i])));
  return m;
}

// Every clip of `dir` against its fixture; `min_clips` guards against an empty or misnamed folder.
void check_clips(const std::string& dir, size_t min_clips) {
  const std::vector<std::string> names = clips(dir);
  REQUIRE(names.size() >= min_clips);
  m2d::AnalysisConfig cfg;
  cfg.threads = 2;
  for (const std::string& clip : names) {
    CAPTURE(clip);
    const std::string audio = audio_of(dir, clip);
    auto z = m2d_test::npz_read(dir + "/" + clip + ".ref.npz",
                                 {"y_head", "y_mid", "y_tail", "S", "S_db", "onset_env", "tempo", "beat_frames",
                                  "beat_times", "tempogram_mean", "beat_localscore", "beat_cumscore"});
    nlohmann::json meta;
    std::ifstream(dir + "/" + clip + ".ref.json") >> meta;
    const m2d::AnalysisResult r = m2d::analyze_file(audio, cfg);

    // Samples: decoder + downmix + resampler.
    const std::vector<float> y_head = z["y_head"].to_float(), y_mid = z["y_mid"].to_float(), y_tail = z["y_tail"].to_float();
    REQUIRE(r.n_samples == meta["y"]["length"].get<int64_t>());
    const size_t mid = meta["y"]["mid_offset"].get<size_t>();
    const double e_head = max_abs_diff(r.samples.data(), y_head.data(), y_head.size());
    const double e_mid = max_abs_diff(r.samples.data() + mid, y_mid.data(), y_mid.size());
    const double e_tail = max_abs_diff(r.samples.data() + r.samples.size() - y_tail.size(), y_tail.data(), y_tail.size());
    const double e_y = std::max({e_head, e_mid, e_tail});
    if (!r.resampled) CHECK(e_y <= 1e-7);  // same libsndfile: the decoder output itself
    CHECK(e_y <= 2e-5);

    // Mel dB.
    const m2d::NpyArray& sdb_arr = z["S_db"];
    REQUIRE(sdb_arr.shape.size() == 2);
    REQUIRE(sdb_arr.shape[0] == r.mel_db.rows);
    REQUIRE(sdb_arr.shape[1] == r.mel_db.cols);
    const std::vector<float> sdb = sdb_arr.to_float();
    std::vector<double> err;
    for (size_t i = 0; i < sdb.size(); ++i)
      if (sdb[i] > -60.f) err.push_back(std::fabs(static_cast<double>(r.mel_db.data[i]) - sdb[i]));
    const double med = percentile(err, 50), p99 = percentile(err, 99);
    CHECK(med <= 0.01);
    CHECK(p99 <= 0.1);
    const std::vector<float> s_ref = z["S"].to_float();
    double s_max = 0, s_err = 0;
    for (size_t i = 0; i < s_ref.size(); ++i) {
      s_max = std::max(s_max, static_cast<double>(s_ref[i]));
      s_err = std::max(s_err, std::fabs(static_cast<double>(r.mel.data[i]) - s_ref[i]));
    }

    // Onset, tempo, beats.
    const std::vector<float> onset = z["onset_env"].to_float();
    REQUIRE(onset.size() == r.onset.size());
    double corr = 1.0;
    bool ref_flat = std::all_of(onset.begin(), onset.end(), [](float v) { return v == 0.f; });
    if (ref_flat) {
      CHECK(std::all_of(r.onset.begin(), r.onset.end(), [](float v) { return v == 0.f; }));
    } else {
      corr = pearson(r.onset, onset);
      CHECK(corr >= 0.999);
    }
    const double tempo_ref = z["tempo"].to_float()[0];
    if (tempo_ref == 0) CHECK(r.beats.bpm == 0);
    else CHECK(std::fabs(r.beats.bpm - tempo_ref) <= 0.01 * tempo_ref);
    const std::vector<float> bf = z["beat_frames"].to_float();
    size_t matched = 0;
    for (float b : bf) {
      bool hit = false;
      for (int64_t m : r.beats.frames) hit = hit || std::llabs(m - static_cast<int64_t>(b)) <= 1;
      matched += hit;
    }
    const double hit_rate = bf.empty() ? (r.beats.frames.empty() ? 1.0 : 0.0) : static_cast<double>(matched) / bf.size();
    CHECK(hit_rate >= 0.95);
    CHECK(std::llabs(static_cast<long long>(bf.size()) - static_cast<long long>(r.beats.frames.size())) <= 2);
    bool exact = bf.size() == r.beats.frames.size();
    for (size_t i = 0; exact && i < bf.size(); ++i) exact = static_cast<int64_t>(bf[i]) == r.beats.frames[i];

    // Intermediates, when the fixture has them.
    double e_tg = 0, e_ls = 0, e_cs = 0;
    if (z.count("tempogram_mean")) {
      const std::vector<float> tg = z["tempogram_mean"].to_float();
      REQUIRE(tg.size() == r.beats.tempogram_mean.size());
      for (size_t i = 0; i < tg.size(); ++i) e_tg = std::max(e_tg, std::fabs(r.beats.tempogram_mean[i] - tg[i]));
      CHECK(e_tg <= 1e-4);
    }
    if (z.count("beat_localscore")) {
      const m2d::NpyArray& ls_a = z["beat_localscore"];
      const m2d::NpyArray& cs_a = z["beat_cumscore"];
      std::vector<double> ls(static_cast<size_t>(ls_a.size())), cs(static_cast<size_t>(cs_a.size()));
      const std::vector<float> lsf = ls_a.to_float(), csf = cs_a.to_float();
      REQUIRE(lsf.size() == r.beats.localscore.size());
      REQUIRE(csf.size() == r.beats.cumscore.size());
      double ls_max = 0, cs_max = 0;
      for (size_t i = 0; i < lsf.size(); ++i) {
        e_ls = std::max(e_ls, std::fabs(r.beats.localscore[i] - lsf[i]));
        e_cs = std::max(e_cs, std::fabs(r.beats.cumscore[i] - csf[i]));
        ls_max = std::max(ls_max, std::fabs(static_cast<double>(lsf[i])));
        cs_max = std::max(cs_max, std::fabs(static_cast<double>(csf[i])));
      }
      e_ls /= std::max(ls_max, 1e-30);
      e_cs /= std::max(cs_max, 1e-30);
      CHECK(e_ls <= 1e-4);
      CHECK(e_cs <= 1e-4);
    }

    std::ostringstream msg;
    msg.precision(3);
    msg << clip << ": sr " << r.native.sample_rate << (r.resampled ? " resampled" : " native") << ", y max|err| "
        << e_y << ", S max|err|/max " << s_err / std::max(s_max, 1e-30) << ", S_db>-60 median " << med << " dB p99 "
        << p99 << " dB, onset r " << std::fixed;
    msg.precision(7);
    msg << corr;
    msg.precision(2);
    msg << ", tempo " << r.beats.bpm << "/" << tempo_ref << ", beats " << r.beats.frames.size() << "/" << bf.size()
        << " hit " << hit_rate << (exact ? " (identical)" : "") << std::scientific << std::setprecision(1)
        << ", tempogram max|err| " << e_tg << ", localscore rel " << e_ls << ", cumscore rel " << e_cs;
    const std::string gt = dir + "/" + clip + ".gt.json";
    if (fs::exists(gt)) {
      nlohmann::json g;
      std::ifstream(gt) >> g;
      const std::vector<double> ref = g["beats"].get<std::vector<double>>();
      std::vector<double> fixture_times;
      for (float t : z["beat_times"].to_float()) fixture_times.push_back(t);
      msg << std::fixed << std::setprecision(3) << ", F(70ms) m2d " << f_measure(ref, r.beats.times) << " librosa "
          << f_measure(ref, fixture_times);
    }
    MESSAGE(msg.str());
  }
}

}  // namespace

TEST_SUITE("audio") {
TEST_CASE("corpus: the bundled clips match their librosa fixtures") {
  check_clips(m2d_test::data_corpus(), 6);
}
}

TEST_SUITE("corpus") {
TEST_CASE("corpus: every clip of the full corpus matches its librosa fixture") {
  M2D_REQUIRE_CORPUS();
  check_clips(m2d_test::full_corpus(), 20);
}
}

// Song-level composition of melody, structure and phrases; see song.h.
#include "phrase/song.h"

#include <algorithm>
#include <exception>
#include <string>
#include <thread>

#include "common/error.h"

namespace m2d {

void validate(const SongConfig& c) {
  if (!(c.rest_min_seconds > 0)) throw Error(Status::bad_argument, "phrases: rest_min_seconds must be > 0");
  if (!(c.long_tone_cents > 0)) throw Error(Status::bad_argument, "phrases: long_tone_cents must be > 0");
  validate(c.segment);
  validate(c.phrase);
  validate(c.tensor);
}

SongPhrases analyze_phrases(const AnalysisResult& r, const SongConfig& cfg_in, int threads, Profile* profile) {
  validate(cfg_in);
  if (r.n_samples > 0 && r.samples.size() != static_cast<size_t>(r.n_samples))
    throw Error(Status::bad_argument, r.source + ": phrases need the analysed samples (AnalysisConfig::keep_samples)");
  SongPhrases s;
  // The structure (mel and beats) does not need the melody (samples): with two threads or more it
  // runs beside the melody on a thread of its own, its eigensolver being serial, while the
  // melody's frames keep the OpenMP threads busy. Each writes only its own fields.
  std::vector<int> beat_frames(r.beats.frames.begin(), r.beats.frames.end());
  auto structure = [&] {
    Profile::Scope structure_stage(profile, "structure");
    // Structure on beat-synchronous columns; column j covers frames [b_j, b_{j+1}).
    const Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> mel(
        r.mel.data.data(), r.mel.rows, r.mel.cols);
    s.segmentation = segment_song(mel, beat_frames, cfg_in.segment);
  };
  std::exception_ptr structure_error;
  std::thread beside;
  if (threads > 1)
    beside = std::thread([&] {
      try {
        structure();
      } catch (...) {
        structure_error = std::current_exception();
      }
    });
  try {
    Profile::Scope melody_stage(profile, "melody");
    MelodyConfig mc = cfg_in.melody;
    mc.sample_rate = r.sample_rate;
    const MelodyExtractor melody(mc);
    s.melody = melody.compute(r.samples.data(), static_cast<int64_t>(r.samples.size()), threads);
    s.rests = melody_rests(s.melody, cfg_in.rest_min_seconds);
    s.long_tones = melody_long_tones(s.melody, r.beats.times, cfg_in.long_tone_cents);
  } catch (...) {
    if (beside.joinable()) beside.join();
    throw;
  }
  if (beside.joinable()) {
    beside.join();
    if (structure_error) std::rethrow_exception(structure_error);
  } else {
    structure();
  }
  const int n_frames = static_cast<int>(r.mel.cols);
  std::vector<int> b = {0, n_frames};
  for (int f : beat_frames) b.push_back(std::clamp(f, 0, n_frames));
  std::sort(b.begin(), b.end());
  b.erase(std::unique(b.begin(), b.end()), b.end());
  const double spf = static_cast<double>(r.hop_length) / r.sample_rate;
  const auto& starts = s.segmentation.starts;
  for (size_t i = 0; i < starts.size(); ++i) {
    Fragment f;
    f.start = i == 0 ? 0.0 : b[starts[i]] * spf;
    f.end = i + 1 < starts.size() ? b[starts[i + 1]] * spf : r.duration;
    f.label = s.segmentation.labels[starts[i]];
    s.fragments.push_back(f);
  }
  if (s.fragments.empty()) s.fragments.push_back({0.0, r.duration, 0});

  PhraseInput in;
  in.beat_times = r.beats.times;
  in.duration = std::max(r.duration, r.beats.times.empty() ? 0.0 : r.beats.times.back());
  for (int64_t f : r.beats.frames)
    in.beat_onset.push_back(f >= 0 && f < static_cast<int64_t>(r.onset.size()) ? r.onset[f] : 0.f);
  for (size_t i = 1; i < s.fragments.size(); ++i) in.boundaries.push_back(s.fragments[i].start);
  in.rests = s.rests;
  in.long_tones = s.long_tones;
  s.phrases = cut_phrases(in, cfg_in.phrase);
  return s;
}

std::vector<float> song_phrase_tensors(const AnalysisResult& r, const SongPhrases& s, const PhraseTensorConfig& cfg_in) {
  PhraseTensorConfig cfg = cfg_in;
  cfg.sample_rate = r.sample_rate;
  cfg.hop_length = r.hop_length;
  Eigen::MatrixXf db(r.mel_db.rows, r.mel_db.cols);
  for (int64_t m = 0; m < r.mel_db.rows; ++m)
    for (int64_t t = 0; t < r.mel_db.cols; ++t) db(m, t) = r.mel_db.at(m, t);
  return phrase_tensors(db, s.phrases, cfg);
}

nlohmann::json phrases_json(const SongPhrases& s) {
  nlohmann::json j;
  std::vector<double> times(s.melody.f0_hz.size());
  for (size_t k = 0; k < times.size(); ++k) times[k] = s.melody.time(k);
  std::vector<int> voiced(s.melody.voiced.begin(), s.melody.voiced.end());
  j["melody"] = {{"hop_seconds", s.melody.hop_seconds}, {"times", times}, {"f0_hz", s.melody.f0_hz}, {"voiced", voiced}};
  auto spans = [](const std::vector<TimeSpan>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const TimeSpan& t : v) a.push_back({t.start, t.end});
    return a;
  };
  j["rests"] = spans(s.rests);
  j["long_tones"] = spans(s.long_tones);
  j["structure"] = {{"n_types", s.segmentation.n_types}, {"mu", s.segmentation.mu}, {"sigma", s.segmentation.sigma}};
  j["fragments"] = nlohmann::json::array();
  for (const Fragment& f : s.fragments) j["fragments"].push_back({{"start", f.start}, {"end", f.end}, {"label", f.label}});
  j["phrases"] = nlohmann::json::array();
  for (const Phrase& p : s.phrases) {
    std::vector<int> beats;
    for (int b = p.first_beat; b < p.end_beat; ++b) beats.push_back(b);
    j["phrases"].push_back({{"start", p.start}, {"end", p.end}, {"first_beat", p.first_beat}, {"end_beat", p.end_beat},
                            {"beats", beats}, {"end_reason", phrase_end_name(p.why)}});
  }
  return j;
}

}  // namespace m2d

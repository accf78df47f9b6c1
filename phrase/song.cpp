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
  PhraseConfig pc = cfg_in.phrase;
  if (r.beat_tracker == BeatTracker::m2d && r.bars.meter > 0 && r.bars.positions.size() == r.beats.times.size()) {
    s.beat_positions = r.bars.positions;
    pc = phrase_config_in_bars(pc, r.bars.meter, r.bars.phase);
  }
  s.phrases = cut_phrases(in, pc);
  return s;
}

PhraseConfig phrase_config_in_bars(const PhraseConfig& cfg, int meter, int first_downbeat) {
  if (meter <= 0) return cfg;
  PhraseConfig pc = cfg;
  // A 2-beat bar is too short for a phrase unit (min_beats 6): pairs of bars from the first downbeat.
  pc.beats_per_bar = meter == 2 ? 4 : meter;
  pc.bar_phase = first_downbeat;
  int cap = -1;
  for (int units : {2, 4}) {  // 2 or 4 bars (of 2/4: 4 or 8 bars, 8 or 16 beats)
    const int len = units * pc.beats_per_bar;
    if (len >= pc.min_beats && len <= pc.max_beats && (cap < 0 || std::abs(len - cfg.cap_beat) < std::abs(cap - cfg.cap_beat)))
      cap = len;
  }
  if (cap < 0)  // no 2- or 4-bar length fits [min_beats, max_beats]: the nearest whole bars
    for (int len = pc.beats_per_bar; len <= pc.max_beats; len += pc.beats_per_bar)
      if (len >= pc.min_beats && (cap < 0 || std::abs(len - cfg.cap_beat) < std::abs(cap - cfg.cap_beat))) cap = len;
  if (cap > 0) pc.cap_beat = cap;
  return pc;
}

int phrase_bars(const std::vector<int>& pos, const Phrase& p) {
  int bars = 0;
  for (int b = p.first_beat; b < p.end_beat && b < static_cast<int>(pos.size()); ++b) bars += pos[b] == 1;
  return bars;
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
    nlohmann::json q = {{"start", p.start}, {"end", p.end}, {"first_beat", p.first_beat}, {"end_beat", p.end_beat},
                        {"beats", beats}, {"end_reason", phrase_end_name(p.why)}};
    if (!s.beat_positions.empty()) {
      std::vector<int> pos;
      for (int b = p.first_beat; b < p.end_beat && b < static_cast<int>(s.beat_positions.size()); ++b)
        pos.push_back(s.beat_positions[b]);
      q["bars"] = phrase_bars(s.beat_positions, p);
      q["beat_positions"] = pos;
    }
    j["phrases"].push_back(q);
  }
  return j;
}

CapRule parse_cap_rule(const std::string& text) {
  if (text == "cap_beat") return CapRule::cap_beat;
  if (text == "strongest_onset") return CapRule::strongest_onset;
  throw Error(Status::bad_argument, "--cap-rule '" + text + "' is not cap_beat or strongest_onset");
}

SongAnalysis analyze_song_file(const std::string& path, AnalysisConfig config, const SongConfig& song,
                               Profile* profile) {
  validate(song);
  config.keep_samples = true;  // the melody reads the samples
  SongAnalysis out;
  out.analysis = analyze_file(path, config);
  add_analysis_stages(profile, out.analysis);
  out.song = analyze_phrases(out.analysis, song, config.threads, profile);
  out.json = analysis_json(out.analysis);
  out.json.update(phrases_json(out.song));
  return out;
}

}  // namespace m2d

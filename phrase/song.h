// Melody, structure and music phrases of one analysed song (SPEC §3-§4) in one call, on top of
// the front end's AnalysisResult (audio/analysis.h): melody f0 and voicing -> rests and long
// tones; beat-synchronous Laplacian segmentation -> fragments; phrase cutting; and the
// [N, 1, 128, 128] encoder inputs. Deterministic: the same input gives the same phrases for
// every thread count. Thread-safe (no shared state); `threads` OpenMP threads inside the melody.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "audio/analysis.h"
#include "audio/melody.h"
#include "common/profile.h"
#include "phrase/phrase_cut.h"
#include "phrase/phrase_tensor.h"
#include "phrase/segment.h"

namespace m2d {

struct SongConfig {
  MelodyConfig melody;            // sample_rate is taken from the analysis
  double rest_min_seconds = 0.2;  // SPEC §3: a rest is unvoiced for at least this long, > 0
  double long_tone_cents = 50;    // SPEC §3: a long tone stays within +-this for a beat, > 0
  SegmentConfig segment;
  PhraseConfig phrase;
  PhraseTensorConfig tensor;      // sample_rate and hop_length are taken from the analysis
};

void validate(const SongConfig& cfg);  // throws Error(bad_argument) naming the field

struct Fragment {
  double start = 0, end = 0;  // seconds
  int label = 0;              // segment type, 0..n_types-1 in order of first appearance
};

struct SongPhrases {
  Melody melody;
  std::vector<TimeSpan> rests, long_tones;
  Segmentation segmentation;       // per beat-synchronous column
  std::vector<Fragment> fragments; // tiling [0, duration]
  std::vector<Phrase> phrases;     // tiling [0, duration]
  std::vector<int> beat_positions; // per beat its place in the bar, 1..meter (m2d tracker; empty with librosa's)
};

// The phrase cutter's settings for a song in bars (m2d tracker): bar lines on the downbeats,
// 2-beat bars grouped in pairs, a capped phrase 2 or 4 bars (pairs) long (the one nearest cap_beat).
// Unchanged when meter is 0 (librosa's tracker keeps its fixed 4-beat grid from the first beat).
PhraseConfig phrase_config_in_bars(const PhraseConfig& cfg, int meter, int first_downbeat);

// Whole bars of a phrase: the downbeats among its beats [first_beat, end_beat).
int phrase_bars(const std::vector<int>& beat_positions, const Phrase& p);

// Needs r.samples (AnalysisConfig::keep_samples). Throws Error(bad_argument) when they are absent.
// `profile` (may be null) receives the stages "melody" and "structure" (segmentation + cutting).
SongPhrases analyze_phrases(const AnalysisResult& r, const SongConfig& cfg, int threads, Profile* profile = nullptr);

// The encoder inputs of all phrases, [N x frames x n_mels] from r.mel_db.
std::vector<float> song_phrase_tensors(const AnalysisResult& r, const SongPhrases& s, const PhraseTensorConfig& cfg);

// {"melody": {"hop_seconds", "times", "f0_hz", "voiced"}, "rests": [[s, e]...], "long_tones": [...],
//  "structure": {"n_types", "mu", "sigma"}, "fragments": [{"start", "end", "label"}...],
//  "phrases": [{"start", "end", "first_beat", "end_beat", "beats": [indices], "end_reason"}...]}; with bar
//  positions (m2d tracker) each phrase also has "bars" and "beat_positions".
nlohmann::json phrases_json(const SongPhrases& s);

// "cap_beat" | "strongest_onset"; anything else is Error(bad_argument) naming the option.
CapRule parse_cap_rule(const std::string& text);

// One file through the front end, melody, structure and phrases: what m2d-analyze --json writes
// and m2d.analyze (Python) returns. `json` is analysis_json(analysis) updated with
// phrases_json(song). Validates `song`; keeps the samples (the melody reads them).
struct SongAnalysis {
  AnalysisResult analysis;
  SongPhrases song;
  nlohmann::json json;
};
// `profile` (may be null) receives the front end's stages and analyze_phrases' ones.
SongAnalysis analyze_song_file(const std::string& path, AnalysisConfig config, const SongConfig& song,
                               Profile* profile = nullptr);

}  // namespace m2d

// Melody, structure and music phrases of one analysed song (SPEC §3-§4) in one call, on top of
// the front end's AnalysisResult (audio/analysis.h): melody f0 and voicing -> rests and long
// tones; beat-synchronous Laplacian segmentation -> fragments; phrase cutting; and the
// [N, 1, 128, 128] encoder inputs. Deterministic: the same input gives the same phrases for
// every thread count. Thread-safe (no shared state); `threads` OpenMP threads inside the melody.
#pragma once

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
};

// Needs r.samples (AnalysisConfig::keep_samples). Throws Error(bad_argument) when they are absent.
// `profile` (may be null) receives the stages "melody" and "structure" (segmentation + cutting).
SongPhrases analyze_phrases(const AnalysisResult& r, const SongConfig& cfg, int threads, Profile* profile = nullptr);

// The encoder inputs of all phrases, [N x frames x n_mels] from r.mel_db.
std::vector<float> song_phrase_tensors(const AnalysisResult& r, const SongPhrases& s, const PhraseTensorConfig& cfg);

// {"melody": {"hop_seconds", "times", "f0_hz", "voiced"}, "rests": [[s, e]...], "long_tones": [...],
//  "structure": {"n_types", "mu", "sigma"}, "fragments": [{"start", "end", "label"}...],
//  "phrases": [{"start", "end", "first_beat", "end_beat", "beats": [indices], "end_reason"}...]}
nlohmann::json phrases_json(const SongPhrases& s);

}  // namespace m2d

// The front end in one call: decode -> mono -> resample to the analysis rate -> mel power
// spectrogram -> power_to_db(ref=max) -> onset strength -> tempo and beats. Every step matches
// the librosa 0.9.2 calls of the corpus fixtures (each <clip>.ref.json lists them under "calls",
// tests/data/corpus) with the default config (SPEC §3, docs/design.md).
//
// Memory: decoding and resampling are streamed (chunks of kDecodeChunk frames), so a song costs
// its mono samples at the analysis rate, the mel spectrogram and the resampler's filter table
// (a few MB), not the decoded file. Thread-safe: analyses may run concurrently on different
// configs/results; `threads` OpenMP threads are used inside one call.
//
// Other front-end stages (melody, structure, phrases) extend AnalysisResult by composing it
// (see analysis_json for the JSON that m2d-analyze writes).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "audio/beat.h"
#include "audio/beat_net.h"
#include "audio/beat_tracker.h"
#include "audio/db.h"
#include "audio/decode.h"
#include "audio/downbeat.h"
#include "audio/mel.h"
#include "audio/onset.h"
#include "audio/resample.h"
#include "common/profile.h"

namespace m2d {

// Which beat tracker fills AnalysisResult::beats: librosa's (audio/beat.h, the fixtures' and the
// models' one, no bars) or m2d's (audio/beat_tracker.h, with downbeats and meter, audio/downbeat.h).
enum class BeatTracker { librosa, m2d };
const char* beat_tracker_name(BeatTracker t);      // "librosa" / "m2d"
BeatTracker parse_beat_tracker(const std::string& name);  // throws Error(bad_argument)

struct AnalysisConfig {
  int sample_rate = 22050;                 // Hz, the analysis rate; files at another rate are resampled
  ResamplerKind resampler = ResamplerKind::kaiser_best;
  MelConfig mel;                           // its sample_rate is overridden by sample_rate
  DbConfig db;                             // for mel_db (ref = max)
  OnsetConfig onset;                       // its n_fft/hop_length are overridden by mel's
  BeatConfig beat;                         // its sample_rate/hop_length are overridden by mel's
  BeatTracker beat_tracker = BeatTracker::librosa;  // the library's default keeps librosa parity
  MusicalBeatConfig m2d_beat;              // for BeatTracker::m2d; rate, hop, n_fft from mel's
  MeterConfig meter;                       // for BeatTracker::m2d; rate and hop from mel's
  int threads = 2;                         // >= 1
  bool keep_samples = true;                // keep y (the resampled mono signal) in the result
};

struct AnalysisResult {
  std::string source;                      // the path analysed
  AudioInfo native;                        // what the file is
  bool resampled = false;
  std::string resampler;                   // "kaiser_best" / "soxr" / "none"
  int sample_rate = 0;                     // of y, mel, onset (Hz)
  int64_t n_samples = 0;                   // length of y
  double duration = 0;                     // seconds: n_samples / sample_rate
  int hop_length = 0;
  std::vector<float> samples;              // y (empty unless keep_samples)
  Matrix mel;                              // [n_mels, T] power
  Matrix mel_db;                           // [n_mels, T] power_to_db(mel, ref=max)
  std::vector<float> onset;                // [T]
  BeatResult beats;                        // the chosen tracker's bpm, frames, times (intermediates: librosa only)
  BeatTracker beat_tracker = BeatTracker::librosa;
  BarResult bars;                          // meter, downbeats, beat positions (BeatTracker::m2d only; meter 0 else)
  BeatActivation activation;               // the beat network's (BeatTracker::m2d with 128 mel bands; else empty)
  std::vector<TempoCandidate> tempo_candidates;  // what the m2d tracker weighed (with the beat network)
  std::optional<TempoLevelConfidence> tempo_level;  // how sure its level choice is (with the beat network)
  // Seconds per stage of this call (load = decode + downmix + resample, streamed together;
  // decode and resample are its two parts): wall clock, and the process CPU time (all threads),
  // which stays meaningful on a loaded machine.
  struct Timings { double load = 0, decode = 0, resample = 0, mel = 0, mel_db = 0, onset = 0, beats = 0; } seconds, cpu_seconds;
};

// Validates every part of the config; throws Error(bad_argument) naming the field.
void validate(const AnalysisConfig& config);

// Decodes and resamples `path` to config.sample_rate mono, as librosa.load(path, sr, mono=True).
// Throws Error(io_error / bad_file) naming the file: unreadable, not audio, no frames, a
// non-finite sample (with its index), a signal too short to resample.
std::vector<float> load_audio(const std::string& path, const AnalysisConfig& config, AudioInfo* native = nullptr);

// The whole front end on a file, or on samples already at config.sample_rate.
AnalysisResult analyze_file(const std::string& path, const AnalysisConfig& config = {});
AnalysisResult analyze_samples(std::vector<float> y, const AnalysisConfig& config = {});
// Same on an encoded file held in memory (any format libsndfile reads); `name` stands for the
// file in messages and in the result's source.
AnalysisResult analyze_memory(const std::string& name, const void* data, size_t bytes, const AnalysisConfig& config = {});

// {"source", "sample_rate", "duration", "tempo", "beats" (s), "beat_frames", "n_frames",
//  with BeatTracker::m2d also "beat_tracker", "downbeats" (s), "beat_positions", "meter", "meter_confidence",
//  "tempo_confidence" and "tempo_alternative" (null without the beat network's level choice),
//  "hop_length", "native": {...}, "resampled", "resampler", "seconds" and "cpu_seconds": {per stage}}.
nlohmann::json analysis_json(const AnalysisResult& result);

// The front end's stages of `result` (its seconds / cpu_seconds) into `profile` (may be null):
// decode, resample, STFT/mel (mel + dB), onset/beats.
void add_analysis_stages(Profile* profile, const AnalysisResult& result);

}  // namespace m2d

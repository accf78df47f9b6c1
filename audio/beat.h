// Tempo estimation and beat tracking from an onset envelope, as librosa 0.9.2 `beat.tempo` and
// `beat.beat_track(onset_envelope=...)` (Ellis 2007, "Beat tracking by dynamic programming").
//
// tempo: autocorrelation tempogram (windows of ac_size seconds, periodic Hann, centred with
// linear-ramp padding, each frame normalised by its max), averaged over frames, weighted by a
// log-normal prior around start_bpm, lags above max_tempo excluded; the best lag's BPM.
// beats: local score = onset / std(onset, ddof=1) convolved with a Gaussian of the beat period;
// DP over predecessors 2 periods to half a period back with penalty -tightness*log(gap/period)^2;
// last beat = last local max of the cumulative score above half the median local max; backtrack;
// trim weak beats at both ends (and, as librosa does, always the last valid one).
#pragma once

#include <cstdint>
#include <vector>

namespace m2d {

struct TempoConfig {            // defaults = librosa.beat.tempo
  int sample_rate = 22050;      // Hz of the signal the onset envelope came from, > 0
  int hop_length = 512;         // samples per onset frame, > 0
  double start_bpm = 120;       // prior centre, > 0
  double std_bpm = 1.0;         // prior width in octaves, > 0
  double ac_size = 8.0;         // seconds of autocorrelation window, > 0
  double max_tempo = 320;       // BPM; lags faster than this are excluded; <= 0 disables
  int threads = 1;              // OpenMP threads for the tempogram, >= 1
};

struct TempoResult {
  double bpm = 0;                       // 0 when the onset envelope is all zero
  int win_length = 0;                   // autocorrelation window, frames
  std::vector<double> tempogram_mean;   // [win_length], empty when bpm == 0
};

// Throws Error(bad_argument) on a bad config.
TempoResult estimate_tempo(const std::vector<float>& onset, const TempoConfig& config = {});

struct BeatConfig {             // defaults = librosa.beat.beat_track
  TempoConfig tempo;
  double tightness = 100;       // > 0
  bool trim = true;             // drop weak leading/trailing beats
  double bpm = 0;               // > 0: use this tempo instead of estimating it
};

struct BeatResult {
  double bpm = 0;
  std::vector<int64_t> frames;          // beat frame indices, ascending
  std::vector<double> times;            // seconds: frames * hop / sr
  std::vector<double> tempogram_mean;   // from the tempo estimate (empty if bpm was given)
  std::vector<double> localscore;       // [T], empty when there are no onsets
  std::vector<double> cumscore;         // [T]
  int period = 0;                       // frames per beat used by the tracker
};

// onset: the onset envelope [T] (onset_strength). An all-zero envelope gives bpm 0, no beats.
BeatResult beat_track(const std::vector<float>& onset, const BeatConfig& config = {});

}  // namespace m2d

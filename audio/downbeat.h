// Downbeats and meter from beats (docs/beats.md): per beat three cues, each standardised over
// the song: harmonic change (distance between the log-mel spectra, 150 Hz - 2 kHz, of the beat
// before and the beat after), low-band onset (spectral flux below 150 Hz: bass and kick) and
// accent (the onset envelope at the beat). A phase vote then scores every hypothesis "meter M
// (2, 3 or 4 beats per bar), bar lines at beats i with i % M == phase" by the mean cue on its bar
// lines minus the mean on the other beats, and takes the best. 6/8 is counted in dotted quarters:
// 2 beats per bar. Pure function of its input; deterministic, thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "audio/mel.h"

namespace m2d {

struct MeterConfig {
  int sample_rate = 22050;       // Hz, > 0
  int hop_length = 512;          // samples per frame, > 0
  double low_hz = 150;           // low band: mel bands centred below this, > 0
  double mid_hz = 2000;          // harmonic band: [low_hz, mid_hz], > low_hz
  double weight_harmonic = 1.0, weight_low = 0.6, weight_accent = 0.3;  // >= 0, not all 0
  double prior_four = 0.05;      // score bonus of 4 beats per bar (the common case), >= 0
  double weight_network = 1.0;   // of the beat network's downbeat activation (audio/beat_net.h), >= 0
};

void validate(const MeterConfig& c);  // throws Error(bad_argument) naming the field

struct BarResult {
  int meter = 0;                     // beats per bar: 2, 3 or 4; 0 when there are too few beats
  int phase = 0;                     // index of the first downbeat among the beats, in [0, meter)
  double confidence = 0;             // [0, 1]: margin of the chosen hypothesis over the runner-up
  std::vector<int> positions;        // per beat, 1..meter (1 = downbeat); empty with meter 0
  std::vector<double> downbeats;     // seconds
  std::vector<double> scores;        // per hypothesis (meter 2 phases 0-1, 3 phases 0-2, 4 phases 0-3)
};

// Low-band onset (bass notes, kick drum) of a [n_mels, T] mel power spectrogram (Slaney, fmin 0,
// fmax sr/2): per frame t the summed rise in dB, from frame t-1, of the bands centred below
// low_hz; frame 0 is 0. Aligned as align_librosa_onset's envelope (audio/beat_tracker.h).
std::vector<float> low_band_onset(const Matrix& mel_power, int sample_rate, double low_hz);

// mel_power: [n_mels, T] mel power spectrogram (Slaney, fmin 0, fmax sr/2) of the song;
// onset: its onset envelope [T] aligned to the frames (the m2d tracker's); beat_frames/times: the
// beats; downbeat_activation: the beat network's downbeat activation [T] (a fourth cue, standardised
// like the others; empty: none). Fewer than 8 beats give meter 0 and no downbeats.
BarResult track_bars(const Matrix& mel_power, const std::vector<float>& onset, const std::vector<int64_t>& beat_frames,
                     const std::vector<double>& beat_times, const MeterConfig& config = {},
                     const std::vector<float>& downbeat_activation = {});

}  // namespace m2d

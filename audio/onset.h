// Onset strength (spectral flux on the log-power mel spectrogram), as librosa 0.9.2
// `onset.onset_strength(y, sr, hop_length)`: power_to_db(S) with ref = 1.0, amin 1e-10, top_db
// 80; d[t] = aggregate_m max(0, Sdb[m, t+lag] - Sdb[m, t]) (max_size 1: the reference is S
// itself); then left-padded with lag + n_fft/(2*hop) zeros when centred and cut to the number of
// frames, so onset[0 .. lag+n_fft/(2 hop)-1] == 0 and the last differences fall off.
#pragma once

#include <vector>

#include "audio/mel.h"

namespace m2d {

enum class OnsetAggregate { mean, median };

struct OnsetConfig {                  // defaults = librosa.onset.onset_strength
  int lag = 1;                        // frames, >= 1
  bool center = true;                 // shift by n_fft / (2 hop_length) frames
  int n_fft = 2048, hop_length = 512; // of the mel spectrogram given; only the shift uses them
  OnsetAggregate aggregate = OnsetAggregate::mean;
  float amin = 1e-10f, top_db = 80.f; // of the internal power_to_db (ref = 1.0)
};

// mel_power: [n_mels, T] mel power spectrogram. Returns [T]. Throws Error(bad_argument) on a
// bad config.
std::vector<float> onset_strength(const Matrix& mel_power, const OnsetConfig& config = {});
// The same from power_to_db(mel_power, ref=1.0, amin, top_db) computed by the caller.
std::vector<float> onset_strength_from_db(const Matrix& mel_db_ref_one, const OnsetConfig& config = {});

}  // namespace m2d

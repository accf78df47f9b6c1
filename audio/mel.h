// Mel power spectrogram, as librosa 0.9.2 `feature.melspectrogram(y, sr, n_fft, hop_length,
// n_mels)` computes it: periodic Hann window, centred frames with zero padding (pad_mode
// "constant", the 0.9 default), n_frames = 1 + n // hop, |STFT|^power, then a Slaney-scale,
// Slaney-normalised triangular filter bank (librosa.filters.mel, float32 weights).
//
// Configure once, compute many: the constructor validates, builds the window, the filter bank
// (kept sparse: each band's non-zero bin range) and the FFTW plan; compute() is thread-safe
// and allocates only its per-thread frame buffers once per call.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "audio/fft.h"

namespace m2d {

enum class MelScale { slaney, htk };
enum class MelNorm { slaney, none };

struct MelConfig {                        // defaults = librosa.feature.melspectrogram
  int   sample_rate = 22050;              // Hz, > 0; the input must already be at this rate
  int   n_fft = 2048, hop_length = 512;   // samples; n_fft >= 2, hop_length > 0
  bool  center = true;                    // pad n_fft/2 zeros each side (pad_mode "constant")
  int   n_mels = 128;  float power = 2;   // n_mels in (0, n_fft/2]; power 1 = magnitude, > 0
  float fmin = 0, fmax = 0;               // Hz; fmax 0 means sample_rate/2; 0 <= fmin < fmax <= sr/2
  MelScale scale = MelScale::slaney;  MelNorm norm = MelNorm::slaney;  // htk=False, norm="slaney"
};

// A [rows, cols] float32 matrix, row-major (librosa's [n_mels, n_frames] layout).
struct Matrix {
  int64_t rows = 0, cols = 0;
  std::vector<float> data;
  float at(int64_t r, int64_t c) const { return data[static_cast<size_t>(r * cols + c)]; }
};

// librosa.mel_frequencies(n, fmin, fmax, htk): n band edges in Hz.
std::vector<double> mel_frequencies(int n, double fmin, double fmax, bool htk);

class MelSpectrogram {
 public:
  // Throws Error(bad_argument) naming the field, e.g. "mel: n_mels = 0 is not within (0, n_fft/2]".
  explicit MelSpectrogram(const MelConfig& config);

  const MelConfig& config() const { return config_; }
  int64_t frames_for(int64_t n_samples) const;
  // y: n samples at config().sample_rate. Returns [n_mels, frames_for(n)]. threads >= 1.
  Matrix compute(const float* y, int64_t n, int threads = 1) const;
  // The dense filter bank [n_mels, 1 + n_fft/2] (librosa.filters.mel), for tests.
  Matrix filter_bank() const;

 private:
  MelConfig config_;
  std::vector<float> window_;             // [n_fft]
  std::vector<float> weights_;            // per band, its bins lo..hi-1, concatenated
  std::vector<int> band_lo_, band_hi_;    // [n_mels]
  std::vector<size_t> band_offset_;       // [n_mels] into weights_
  RealFft fft_;
};

}  // namespace m2d

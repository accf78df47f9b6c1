// Predominant melody: f0 per frame with voicing, from polyphonic music, and what the phrase
// cutter takes from it (rests, long tones). Method (docs/melody.md says why):
//   STFT (periodic Hann, centred, zero-padded) -> spectral peaks above a floor relative to the
//   frame's strongest, frequency and magnitude refined by parabolic interpolation of log
//   magnitude -> harmonic-sum pitch salience on a cents grid (Salamon & Gomez 2012, "Melody
//   extraction from polyphonic music signals using pitch contour characteristics", the salience
//   function of Melodia: cos^2 weighting within a semitone, harmonic weight alpha^(h-1)),
//   keeping only candidates that have a peak at their own f0 (so a sub-octave made of even
//   harmonics is no candidate) -> the best few salience peaks per frame -> Viterbi over those
//   candidates, a penalty per semitone of jump -> voiced where the tracked salience stands out
//   from the song's own level and the frame is not silent.
// Configure once (validates, plans the FFT), compute many; compute() is thread-safe, uses
// `threads` OpenMP threads for the per-frame stages and gives identical results for every thread
// count (frames are independent, the tracker is sequential).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace m2d {

struct TimeSpan {
  double start = 0, end = 0;  // seconds, start <= end
};

struct MelodyConfig {
  int sample_rate = 22050;        // Hz of the input, > 0
  int n_fft = 2048;               // samples, >= 64
  int hop_length = 256;           // samples, > 0 (11.6 ms at 22050 Hz)
  float fmin = 150.f;             // lowest f0 candidate, Hz, > 0 (D3: below it the bass line wins)
  float fmax = 1760.f;            // highest f0 candidate, Hz, > fmin
  float bin_cents = 10.f;         // salience grid step, cents, > 0
  int n_harmonics = 10;           // harmonics summed per candidate, >= 1
  float harmonic_weight = 0.8f;   // alpha: harmonic h weighs alpha^(h-1), in (0, 1]
  float peak_floor_db = 40.f;     // peaks more than this below the frame's strongest are ignored, > 0
  float peak_max_hz = 5000.f;     // peaks above this are ignored
  int max_peaks = 40;             // only the strongest peaks of a frame vote, >= 1
  bool require_fundamental = true;  // a candidate needs a spectral peak within a semitone of its f0
  int n_candidates = 8;           // salience peaks per frame the tracker chooses from, >= 1
  float jump_penalty = 0.05f;     // tracker cost per semitone between frames (log-salience units), >= 0
  float octave_bonus = 0.f;       // tracker bonus per octave above fmin: the melody is usually the top line, >= 0
  float voicing_threshold = 0.3f; // voiced if log salience > median + this * std over the song
  float voiced_near_max_db = 3.f;  // ... or if its salience is within this of the song's strongest (a steady, clean melody), >= 0
  float silence_db = -60.f;       // frames whose energy is this far below the loudest are unvoiced
};

struct Melody {
  double hop_seconds = 0;         // frame k is at k * hop_seconds (centred frames)
  std::vector<float> f0_hz;       // per frame; the tracked pitch also where unvoiced
  std::vector<uint8_t> voiced;    // per frame, 0/1
  double time(size_t k) const { return static_cast<double>(k) * hop_seconds; }
};

class MelodyExtractor {
 public:
  // Throws Error(bad_argument) naming the field, e.g. "melody: fmax = 100 Hz must be > fmin = 150 Hz".
  explicit MelodyExtractor(const MelodyConfig& config);
  ~MelodyExtractor();
  MelodyExtractor(const MelodyExtractor&) = delete;
  MelodyExtractor& operator=(const MelodyExtractor&) = delete;

  const MelodyConfig& config() const { return config_; }
  // y: n samples at config().sample_rate. 1 + n / hop frames. threads >= 1.
  Melody compute(const float* y, int64_t n, int threads = 1) const;

 private:
  struct Impl;
  MelodyConfig config_;
  std::unique_ptr<Impl> impl_;
};

// Unvoiced (or silent) stretches of at least `min_seconds`, as [start, end) in seconds; a
// stretch runs from its first unvoiced frame's time to the next voiced frame's time (or the end
// of the last frame).
std::vector<TimeSpan> melody_rests(const Melody& m, double min_seconds = 0.2);

// Voiced stretches whose pitch stays within +-`cents` of the stretch's middle for at least one
// beat (the median inter-beat interval around the stretch; with fewer than 2 beats, `min_seconds`).
std::vector<TimeSpan> melody_long_tones(const Melody& m, const std::vector<double>& beat_times,
                                        double cents = 50, double min_seconds = 0.5);

}  // namespace m2d

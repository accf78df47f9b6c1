// Dance-beat detection on 2D joint coordinates and beat metrics against music beats
// (SPEC §7; the paper's supplementary §5, after Lee et al. 2019, "Dancing to music").
//   V = dS/dt, A = d2S/dt2 by central differences, in units per second (positions in any unit:
//   the rule is invariant to their scale, not to the time unit, so the time unit is fixed at 1 s);
//   |V_t|, |A_t| = sum over joints of the per-joint 2D norm;
//   T_V = mean|V| - alpha_v std|V|, T_A = alpha_a T_V;
//   candidate where |V_t| < T_V and |A_t| > T_A, strength STR_t = (T_V - |V_t|) + (|A_t| - T_A);
//   a candidate is a beat when its STR is the largest among the candidates within w/2 of it.
#pragma once

#include <vector>

namespace m2d {

struct DanceBeatConfig {
  float alpha_v = 0.5f;             // velocity threshold: mean - alpha_v * std
  float alpha_a = 0.57735027f;      // 1/sqrt(3): T_A = alpha_a * T_V
  float window_seconds = 0.4f;      // w: non-maximum suppression window, > 0
  // Gaussian smoothing of the positions before differencing, sigma in s; 0 = none. Finite
  // differences amplify pose jitter (a video pose estimator's or our own blends), so the
  // default smooths by 50 ms, as docs/decisions/006-dance-beat-detector.md explains.
  float smooth_seconds = 0.05f;
  void validate() const;  // throws Error(bad_argument)
};

// `s2d` is [frames, joints, 2] at `fps`. Returns beat times in seconds from frame 0 (frame
// index / fps), ascending. Fewer than 5 frames give no beats. Throws Error(bad_argument) on
// fps <= 0 or joints <= 0.
std::vector<double> detect_dance_beats(const float* s2d, int frames, int joints, float fps, const DanceBeatConfig& config);

struct BeatMetrics {
  int dance_beats = 0, music_beats = 0;
  double beat_coverage = 0;    // #dance beats / #music beats
  double beat_hit_rate = 0;    // #dance beats within +-tolerance of a music beat / #dance beats
  double beat_align_score = 0; // AIST++: mean over music beats of exp(-d^2 / (2 sigma^2)), d = distance to the nearest dance beat
};

// tolerance_seconds: hit window (default 0.1 s); sigma_seconds: AIST++'s sigma = 3 frames at
// 60 fps = 0.05 s. AIST++'s released code averages over music beats (its paper's formula says
// dance beats); we follow the code, so that a dance with few beats cannot score high.
BeatMetrics beat_metrics(const std::vector<double>& dance_beats, const std::vector<double>& music_beats,
                         double tolerance_seconds = 0.1, double sigma_seconds = 0.05);

}  // namespace m2d

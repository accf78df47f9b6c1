#include "dance/beat_detect.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {

void DanceBeatConfig::validate() const {
  if (!(alpha_v >= 0) || !(alpha_a >= 0))
    throw Error(Status::bad_argument, "dance beats: alpha_v and alpha_a must be >= 0");
  if (!(window_seconds > 0)) throw Error(Status::bad_argument, "dance beats: window = " + std::to_string(window_seconds) + " s must be > 0");
  if (!(smooth_seconds >= 0)) throw Error(Status::bad_argument, "dance beats: smoothing sigma must be >= 0");
}

std::vector<double> detect_dance_beats(const float* s2d, int frames, int joints, float fps, const DanceBeatConfig& cfg) {
  cfg.validate();
  if (!(fps > 0)) throw Error(Status::bad_argument, "dance beats: fps = " + std::to_string(fps) + " must be > 0");
  if (joints <= 0) throw Error(Status::bad_argument, "dance beats: joints = " + std::to_string(joints) + " must be > 0");
  if (frames < 5) return {};
  const int width = joints * 2;
  std::vector<double> s(s2d, s2d + static_cast<size_t>(frames) * width);

  if (cfg.smooth_seconds > 0) {
    const double sigma = cfg.smooth_seconds * fps;
    const int radius = static_cast<int>(std::ceil(3 * sigma));
    std::vector<double> kernel(2 * radius + 1);
    for (int i = -radius; i <= radius; ++i) kernel[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
    std::vector<double> out(s.size());
    for (int t = 0; t < frames; ++t)
      for (int c = 0; c < width; ++c) {
        double acc = 0, wsum = 0;
        // Renormalised at the edges instead of padding, so the ends don't fake a stop.
        for (int i = -radius; i <= radius; ++i) {
          const int u = t + i;
          if (u < 0 || u >= frames) continue;
          acc += kernel[i + radius] * s[static_cast<size_t>(u) * width + c];
          wsum += kernel[i + radius];
        }
        out[static_cast<size_t>(t) * width + c] = acc / wsum;
      }
    s.swap(out);
  }

  // Central differences on frames 1..frames-2; the two end frames can't be candidates.
  std::vector<double> v(frames, 0), a(frames, 0);
  for (int t = 1; t + 1 < frames; ++t) {
    const double* p = &s[static_cast<size_t>(t - 1) * width];
    const double* q = &s[static_cast<size_t>(t) * width];
    const double* r = &s[static_cast<size_t>(t + 1) * width];
    for (int j = 0; j < joints; ++j) {
      const double vx = (r[2 * j] - p[2 * j]) * 0.5 * fps, vy = (r[2 * j + 1] - p[2 * j + 1]) * 0.5 * fps;
      const double ax = (r[2 * j] - 2 * q[2 * j] + p[2 * j]) * fps * fps;
      const double ay = (r[2 * j + 1] - 2 * q[2 * j + 1] + p[2 * j + 1]) * fps * fps;
      v[t] += std::sqrt(vx * vx + vy * vy);
      a[t] += std::sqrt(ax * ax + ay * ay);
    }
  }
  const int n = frames - 2;
  double mean = 0, var = 0;
  for (int t = 1; t + 1 < frames; ++t) mean += v[t];
  mean /= n;
  for (int t = 1; t + 1 < frames; ++t) var += (v[t] - mean) * (v[t] - mean);
  const double t_v = mean - cfg.alpha_v * std::sqrt(var / n);
  const double t_a = cfg.alpha_a * t_v;

  std::vector<double> strength(frames, -1);
  for (int t = 1; t + 1 < frames; ++t)
    if (v[t] < t_v && a[t] > t_a) strength[t] = (t_v - v[t]) + (a[t] - t_a);

  // Suppression among candidates only: a fast frame with a large acceleration is no beat and
  // must not hide the stop next to it. Ties keep the earliest frame.
  const int half = std::max(1, static_cast<int>(std::lround(0.5 * cfg.window_seconds * fps)));
  std::vector<double> beats;
  for (int t = 1; t + 1 < frames; ++t) {
    if (strength[t] < 0) continue;
    bool is_max = true;
    for (int u = std::max(1, t - half); u <= std::min(frames - 2, t + half) && is_max; ++u)
      if (u != t && (strength[u] > strength[t] || (strength[u] == strength[t] && u < t))) is_max = false;
    if (is_max) beats.push_back(t / static_cast<double>(fps));
  }
  return beats;
}

BeatMetrics beat_metrics(const std::vector<double>& dance, const std::vector<double>& music, double tol, double sigma) {
  if (!(tol >= 0) || !(sigma > 0)) throw Error(Status::bad_argument, "beat metrics: tolerance must be >= 0 and sigma > 0");
  BeatMetrics m;
  m.dance_beats = static_cast<int>(dance.size());
  m.music_beats = static_cast<int>(music.size());
  auto nearest = [](const std::vector<double>& sorted, double t) {
    auto it = std::lower_bound(sorted.begin(), sorted.end(), t);
    double d = INFINITY;
    if (it != sorted.end()) d = std::min(d, std::fabs(*it - t));
    if (it != sorted.begin()) d = std::min(d, std::fabs(*(it - 1) - t));
    return d;
  };
  std::vector<double> ds(dance), ms(music);
  std::sort(ds.begin(), ds.end());
  std::sort(ms.begin(), ms.end());
  if (!ms.empty()) m.beat_coverage = static_cast<double>(ds.size()) / ms.size();
  if (!ds.empty() && !ms.empty()) {
    int hits = 0;
    for (double t : ds) hits += nearest(ms, t) <= tol + 1e-9;
    m.beat_hit_rate = static_cast<double>(hits) / ds.size();
    double sum = 0;
    for (double t : ms) {
      const double d = nearest(ds, t);
      sum += std::exp(-d * d / (2 * sigma * sigma));
    }
    m.beat_align_score = sum / ms.size();
  }
  return m;
}

}  // namespace m2d

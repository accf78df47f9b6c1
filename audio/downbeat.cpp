// Downbeats and meter; see downbeat.h and docs/beats.md.
#include "audio/downbeat.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

constexpr int kMinBeats = 8;
constexpr int kMeters[] = {2, 3, 4};
constexpr int kFourFirst = 2 + 3;   // index of (meter 4, phase 0) in BarResult::scores
constexpr double kHalfBarShare = 0.6;

void check(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "meter: " + what);
}

double hz_to_mel_slaney(double hz) {
  const double f_sp = 200.0 / 3, min_log_hz = 1000.0, min_log_mel = min_log_hz / f_sp, logstep = std::log(6.4) / 27.0;
  return hz < min_log_hz ? hz / f_sp : min_log_mel + std::log(hz / min_log_hz) / logstep;
}

// The mel band whose centre lies at `hz` (bands are equally spaced in Slaney mel over [0, sr/2]).
int band_at(double hz, int n_mels, int sample_rate) {
  const double top = hz_to_mel_slaney(sample_rate / 2.0);
  const double pos = hz_to_mel_slaney(hz) / top * (n_mels + 1) - 1;
  return std::clamp(static_cast<int>(std::lround(pos)), 0, n_mels);
}

void standardise(std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= v.size();
  for (double x : v) s += (x - m) * (x - m);
  s = std::sqrt(s / v.size());
  for (double& x : v) x = s > 0 ? (x - m) / s : 0.0;
}

double db(const Matrix& mel, int64_t m, int64_t t) { return 10.0 * std::log10(std::max(1e-10f, mel.at(m, t))); }

}  // namespace

std::vector<float> low_band_onset(const Matrix& mel, int sample_rate, double low_hz) {
  check(sample_rate > 0 && low_hz > 0, "low band: sample_rate and low_hz must be > 0");
  const int64_t T = mel.cols;
  const int low_hi = std::max(1, band_at(low_hz, static_cast<int>(mel.rows), sample_rate));
  std::vector<float> flux(static_cast<size_t>(T), 0.f);
  for (int64_t t = 1; t < T; ++t) {
    double s = 0;
    for (int m = 0; m < low_hi; ++m) s += std::max(0.0, db(mel, m, t) - db(mel, m, t - 1));
    flux[t] = static_cast<float>(s);
  }
  return flux;
}

void validate(const MeterConfig& c) {
  check(c.sample_rate > 0, "sample_rate = " + std::to_string(c.sample_rate) + " is not > 0");
  check(c.hop_length > 0, "hop_length = " + std::to_string(c.hop_length) + " is not > 0");
  check(c.low_hz > 0 && c.mid_hz > c.low_hz, "bands: low_hz must be > 0 and mid_hz > low_hz");
  check(c.weight_harmonic >= 0 && c.weight_low >= 0 && c.weight_accent >= 0 &&
            c.weight_harmonic + c.weight_low + c.weight_accent > 0,
        "cue weights must be >= 0 and not all 0");
  check(c.prior_four >= 0, "prior_four must be >= 0");
  check(c.weight_network >= 0, "weight_network must be >= 0");
}

BarResult track_bars(const Matrix& mel, const std::vector<float>& onset, const std::vector<int64_t>& beat_frames,
                     const std::vector<double>& beat_times, const MeterConfig& c,
                     const std::vector<float>& downbeat_activation) {
  validate(c);
  check(beat_frames.size() == beat_times.size(), "beat frames and times differ in number");
  BarResult r;
  const int nb = static_cast<int>(beat_frames.size());
  if (nb < kMinBeats || mel.cols == 0) return r;
  const int64_t T = mel.cols;
  const int n_mels = static_cast<int>(mel.rows);
  const int low_hi = std::max(1, band_at(c.low_hz, n_mels, c.sample_rate));
  const int mid_hi = std::max(low_hi + 1, std::min(n_mels, band_at(c.mid_hz, n_mels, c.sample_rate)));

  const std::vector<float> low_flux = low_band_onset(mel, c.sample_rate, c.low_hz);
  std::vector<int64_t> f(nb + 1);
  for (int i = 0; i < nb; ++i) f[i] = std::clamp<int64_t>(beat_frames[i], 0, T - 1);
  f[nb] = std::min<int64_t>(T, nb > 1 ? f[nb - 1] + (f[nb - 1] - f[nb - 2]) : T);
  // Mean log spectrum of the harmonic band over each beat span [f_i, f_{i+1}).
  const int nh = mid_hi - low_hi;
  std::vector<std::vector<double>> spans(nb, std::vector<double>(nh, 0.0));
  for (int i = 0; i < nb; ++i) {
    const int64_t a = f[i], b = std::max(f[i] + 1, std::min(T, f[i + 1]));
    for (int64_t t = a; t < b; ++t)
      for (int m = 0; m < nh; ++m) spans[i][m] += db(mel, low_hi + m, t);
    for (double& v : spans[i]) v /= static_cast<double>(b - a);
    double mean = 0;
    for (double v : spans[i]) mean += v;
    mean /= nh;
    double norm = 0;
    for (double& v : spans[i]) { v -= mean; norm += v * v; }
    norm = std::sqrt(norm);
    if (norm > 0)
      for (double& v : spans[i]) v /= norm;
  }
  std::vector<double> low(nb, 0.0), acc(nb, 0.0), net(nb, 0.0);
  const bool with_net = !downbeat_activation.empty();
  for (int i = 0; i < nb; ++i)
    for (int64_t t = std::max<int64_t>(0, f[i] - 1); t <= std::min<int64_t>(T - 1, f[i] + 1); ++t) {
      low[i] = std::max(low[i], static_cast<double>(low_flux[t]));
      if (t < static_cast<int64_t>(onset.size())) acc[i] = std::max(acc[i], static_cast<double>(onset[t]));
      if (t < static_cast<int64_t>(downbeat_activation.size()))
        net[i] = std::max(net[i], static_cast<double>(downbeat_activation[t]));
    }
  standardise(low);
  standardise(acc);
  if (with_net) standardise(net);
  // Harmonic change at beat i for bars of m beats: 1 - cosine between the mean (centred) spectra
  // of the m beats after and the m beats before; a bar-long span averages the melody out.
  std::vector<std::vector<double>> prefix(nb + 1, std::vector<double>(nh, 0.0));
  for (int i = 0; i < nb; ++i)
    for (int k = 0; k < nh; ++k) prefix[i + 1][k] = prefix[i][k] + spans[i][k];
  auto harmonic = [&](int m) {
    std::vector<double> h(nb, 0.0);
    std::vector<double> x(nh), y(nh);
    for (int i = 0; i < nb; ++i) {
      const int a0 = std::max(0, i - m), b1 = std::min(nb, i + m);
      if (i - a0 < 1 || b1 - i < 1) continue;
      double xx = 0, yy = 0, xy = 0;
      for (int k = 0; k < nh; ++k) {
        x[k] = prefix[i][k] - prefix[a0][k];
        y[k] = prefix[b1][k] - prefix[i][k];
        xx += x[k] * x[k];
        yy += y[k] * y[k];
        xy += x[k] * y[k];
      }
      h[i] = xx > 0 && yy > 0 ? 1.0 - xy / std::sqrt(xx * yy) : 0.0;
    }
    return h;
  };
  // One scale for the three bar lengths, so that a bar length whose spans don't line up with
  // the chords (all changes alike) keeps its small contrast instead of being stretched to unit variance.
  std::vector<std::vector<double>> harms;
  double pooled = 0;
  int pooled_n = 0;
  for (int m : kMeters) {
    harms.push_back(harmonic(m));
    double mean = 0;
    for (double v : harms.back()) mean += v;
    mean /= nb;
    for (double& v : harms.back()) { v -= mean; pooled += v * v; ++pooled_n; }
  }
  pooled = std::sqrt(pooled / std::max(1, pooled_n));
  if (pooled > 0)
    for (auto& h : harms)
      for (double& v : h) v /= pooled;

  // Phase vote over every (meter, phase).
  double best = -1e300, second = -1e300;
  int best_m = 0, best_p = 0;
  for (int m : kMeters) {
    const std::vector<double>& harm = harms[m - kMeters[0]];
    std::vector<double> cue(nb);
    for (int i = 0; i < nb; ++i)
      cue[i] = c.weight_harmonic * harm[i] + c.weight_low * low[i] + c.weight_accent * acc[i] + c.weight_network * net[i];
    std::vector<double> sum(m, 0.0);
    std::vector<int> cnt(m, 0);
    for (int i = 1; i < nb; ++i) {  // beat 0 has no span before it
      sum[i % m] += cue[i];
      ++cnt[i % m];
    }
    double total = 0;
    int total_n = 0;
    for (int k = 0; k < m; ++k) { total += sum[k]; total_n += cnt[k]; }
    for (int p = 0; p < m; ++p) {
      const double on = sum[p] / std::max(1, cnt[p]);
      const double off = (total - sum[p]) / std::max(1, total_n - cnt[p]);
      const double s = on - off + (m == 4 ? c.prior_four : 0.0);
      r.scores.push_back(s);
      if (s > best) { second = best; best = s; best_m = m; best_p = p; }
      else if (s > second) second = s;
    }
  }
  // 4 beats per bar whose bar line two beats later scores nearly as well is a 2-beat bar
  // counted twice (2/4, 6/8 with a chord per bar): its harmonic spans straddle two bars alike.
  if (best_m == 4) {
    const double other = r.scores[kFourFirst + (best_p + 2) % 4] - c.prior_four;
    if (other >= kHalfBarShare * (best - c.prior_four)) {
      best_m = 2;
      best_p %= 2;
    }
  }
  r.meter = best_m;
  r.phase = best_p;
  r.confidence = best > 0 ? std::clamp((best - second) / best, 0.0, 1.0) : 0.0;
  r.positions.resize(nb);
  for (int i = 0; i < nb; ++i) {
    r.positions[i] = ((i - best_p) % best_m + best_m) % best_m + 1;
    if (r.positions[i] == 1) r.downbeats.push_back(beat_times[i]);
  }
  return r;
}

}  // namespace m2d

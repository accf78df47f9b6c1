#include "audio/beat.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "audio/fft.h"
#include "common/error.h"

namespace m2d {
namespace {

int this_thread() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

void check(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, what);
}

// Python's round(): half to even, whatever the FPU rounding mode.
double round_half_even(double x) {
  if (std::fabs(x - std::trunc(x)) == 0.5) return 2.0 * std::round(x / 2.0);
  return std::round(x);
}

// Smallest 2^a 3^b 5^c >= n: sizes FFTW's codelets handle fastest.
int next_fast_size(int n) {
  for (int m = std::max(n, 1);; ++m) {
    int r = m;
    for (int f : {2, 3, 5})
      while (r % f == 0) r /= f;
    if (r == 1) return m;
  }
}

// numpy median (mean of the two middle values for an even count).
double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  const double hi = v[h];
  if (v.size() % 2) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h));
  return (lo + hi) / 2.0;
}

}  // namespace

TempoResult estimate_tempo(const std::vector<float>& onset, const TempoConfig& c) {
  check(c.sample_rate > 0, "tempo: sample_rate = " + std::to_string(c.sample_rate) + " is not > 0");
  check(c.hop_length > 0, "tempo: hop_length = " + std::to_string(c.hop_length) + " is not > 0");
  check(c.start_bpm > 0, "tempo: start_bpm = " + std::to_string(c.start_bpm) + " is not > 0");
  check(c.std_bpm > 0, "tempo: std_bpm = " + std::to_string(c.std_bpm) + " is not > 0");
  check(c.threads >= 1, "tempo: threads = " + std::to_string(c.threads) + " is not >= 1");
  check(c.ac_size > 0, "tempo: ac_size = " + std::to_string(c.ac_size) + " s is not > 0");
  TempoResult r;
  // librosa.time_to_frames(ac_size): floor(floor(ac_size * sr) / hop).
  const int64_t samples = static_cast<int64_t>(std::floor(c.ac_size * c.sample_rate));
  const int win = static_cast<int>(samples / c.hop_length);
  check(win >= 2, "tempo: ac_size = " + std::to_string(c.ac_size) + " s is shorter than two onset frames");
  r.win_length = win;
  const int64_t T = static_cast<int64_t>(onset.size());
  bool any = false;
  for (float v : onset) any = any || v != 0.f;
  if (!any || T == 0) return r;

  // Padded envelope: win/2 each side, linear ramps from 0 up to the edge value (np.pad linear_ramp).
  const int half = win / 2;
  std::vector<double> padded(static_cast<size_t>(T + 2 * half), 0.0);
  for (int i = 0; i < half; ++i) {
    // np.pad keeps the float32 dtype of the envelope, so the ramps are rounded to float.
    padded[static_cast<size_t>(i)] = static_cast<float>(static_cast<double>(onset[0]) * i / half);
    padded[static_cast<size_t>(T + 2 * half - 1 - i)] =
        static_cast<float>(static_cast<double>(onset[static_cast<size_t>(T - 1)]) * i / half);
  }
  for (int64_t t = 0; t < T; ++t) padded[static_cast<size_t>(half + t)] = onset[static_cast<size_t>(t)];
  std::vector<double> hann(static_cast<size_t>(win));
  for (int i = 0; i < win; ++i) hann[i] = 0.5 + 0.5 * std::cos(-M_PI + i * (2.0 * M_PI / win));

  // Autocorrelation by FFT: a size >= 2*win-1 makes the circular result the linear one.
  const int nfft = next_fast_size(2 * win - 1);
  RealFft fft(nfft);
  const int nb = nfft / 2 + 1;
  std::vector<double> sum(static_cast<size_t>(win), 0.0);
  // frames: util.frame(padded, win, 1)[:, :T]
  // Per-thread buffers made before the parallel region (an exception inside it would terminate).
  std::vector<FftBuffer> bufs, specs, acs;
  std::vector<std::vector<double>> locals(static_cast<size_t>(c.threads), std::vector<double>(static_cast<size_t>(win), 0.0));
  for (int i = 0; i < c.threads; ++i) {
    bufs.emplace_back(static_cast<size_t>(nfft));
    specs.emplace_back(2 * static_cast<size_t>(nb));
    acs.emplace_back(static_cast<size_t>(nfft));
  }
#pragma omp parallel num_threads(c.threads)
  {
    const size_t me = static_cast<size_t>(this_thread());
    FftBuffer& buf = bufs[me];
    FftBuffer& spec = specs[me];
    FftBuffer& ac = acs[me];
    std::vector<double>& local = locals[me];
#pragma omp for schedule(static)
    for (int64_t t = 0; t < T; ++t) {
      float* b = buf.data();
      for (int i = 0; i < win; ++i) b[i] = static_cast<float>(padded[static_cast<size_t>(t + i)] * hann[i]);
      for (int i = win; i < nfft; ++i) b[i] = 0.f;
      fft.forward(b, spec.data());
      float* s = spec.data();
      for (int k = 0; k < nb; ++k) {
        s[2 * k] = s[2 * k] * s[2 * k] + s[2 * k + 1] * s[2 * k + 1];
        s[2 * k + 1] = 0.f;
      }
      fft.inverse(s, ac.data());
      double mx = 0.0;
      for (int i = 0; i < win; ++i) mx = std::max(mx, std::fabs(static_cast<double>(ac.data()[i])));
      // util.normalize(norm=inf): columns with a zero norm stay as they are (all zero).
      const double scale = mx > std::numeric_limits<double>::min() ? 1.0 / mx : 1.0;
      for (int i = 0; i < win; ++i) local[i] += ac.data()[i] * scale;
    }
  }
  for (const std::vector<double>& local : locals)  // fixed order: reproducible for a thread count
    for (int i = 0; i < win; ++i) sum[i] += local[i];
  r.tempogram_mean.resize(static_cast<size_t>(win));
  for (int i = 0; i < win; ++i) r.tempogram_mean[i] = sum[i] / static_cast<double>(T);

  // bpm[lag] = 60 sr / (hop lag); log-normal prior; lags at or above max_tempo get -inf.
  int best = 0;
  double best_v = -std::numeric_limits<double>::infinity();
  bool seen_below_max = false;
  for (int lag = 0; lag < win; ++lag) {
    const double bpm = lag == 0 ? std::numeric_limits<double>::infinity() : 60.0 * c.sample_rate / (c.hop_length * static_cast<double>(lag));
    double prior = -0.5 * std::pow((std::log2(bpm) - std::log2(c.start_bpm)) / c.std_bpm, 2.0);
    if (c.max_tempo > 0) {
      // np.argmax(bpms < max_tempo) is the first such lag; every lag before it is excluded.
      if (bpm < c.max_tempo) seen_below_max = true;
      if (!seen_below_max) prior = -std::numeric_limits<double>::infinity();
    }
    const double v = std::log1p(1e6 * r.tempogram_mean[lag]) + prior;
    if (std::isnan(v)) {  // np.argmax takes the first NaN
      best = lag;
      break;
    }
    if (v > best_v) {
      best_v = v;
      best = lag;
    }
  }
  r.bpm = best == 0 ? 0.0 : 60.0 * c.sample_rate / (c.hop_length * static_cast<double>(best));
  return r;
}

BeatResult beat_track(const std::vector<float>& onset, const BeatConfig& c) {
  check(c.tightness > 0, "beat: tightness = " + std::to_string(c.tightness) + " is not > 0");
  check(c.bpm >= 0, "beat: bpm = " + std::to_string(c.bpm) + " is not >= 0");
  BeatResult r;
  const TempoConfig& tc = c.tempo;
  check(tc.sample_rate > 0 && tc.hop_length > 0, "beat: sample_rate and hop_length must be > 0");
  bool any = false;
  for (float v : onset) any = any || v != 0.f;
  if (!any) return r;  // librosa returns (0, []) at once
  if (c.bpm > 0) {
    r.bpm = c.bpm;
  } else {
    TempoResult t = estimate_tempo(onset, tc);
    r.bpm = t.bpm;
    r.tempogram_mean = std::move(t.tempogram_mean);
  }
  if (!(r.bpm > 0)) return r;
  const double fft_res = static_cast<double>(tc.sample_rate) / tc.hop_length;
  const int period = static_cast<int>(round_half_even(60.0 * fft_res / r.bpm));
  r.period = period;
  if (period < 1) return r;
  const int64_t T = static_cast<int64_t>(onset.size());

  // Local score: onsets / std(ddof=1), 'same' convolution with a Gaussian of +-period frames.
  double mean = 0.0;
  for (float v : onset) mean += v;
  mean /= static_cast<double>(T);
  double var = 0.0;
  for (float v : onset) var += (v - mean) * (v - mean);
  const double sd = T > 1 ? std::sqrt(var / static_cast<double>(T - 1)) : 0.0;
  std::vector<double> norm(static_cast<size_t>(T));
  for (int64_t i = 0; i < T; ++i) norm[i] = sd > 0 ? static_cast<double>(static_cast<float>(onset[i] / static_cast<float>(sd))) : onset[i];
  std::vector<double> gauss(static_cast<size_t>(2 * period + 1));
  for (int k = -period; k <= period; ++k) {
    const double x = k * 32.0 / period;
    gauss[static_cast<size_t>(k + period)] = std::exp(-0.5 * x * x);
  }
  r.localscore.assign(static_cast<size_t>(T), 0.0);
  for (int64_t i = 0; i < T; ++i) {
    double acc = 0.0;
    const int64_t lo = std::max<int64_t>(0, i - period), hi = std::min<int64_t>(T - 1, i + period);
    for (int64_t j = lo; j <= hi; ++j) acc += norm[static_cast<size_t>(j)] * gauss[static_cast<size_t>(period + (i - j))];
    r.localscore[static_cast<size_t>(i)] = acc;
  }
  const std::vector<double>& ls = r.localscore;

  // Dynamic programme.
  const int w_lo = -2 * period;
  const int w_hi = -static_cast<int>(round_half_even(period / 2.0));
  const int wlen = std::max(0, w_hi - w_lo + 1);
  std::vector<double> txwt(static_cast<size_t>(wlen));
  for (int j = 0; j < wlen; ++j) {
    const double g = std::log(-static_cast<double>(w_lo + j) / period);
    txwt[j] = -c.tightness * g * g;
  }
  const double ls_max = *std::max_element(ls.begin(), ls.end());
  r.cumscore.assign(static_cast<size_t>(T), 0.0);
  std::vector<int64_t> backlink(static_cast<size_t>(T), -1);
  bool first_beat = true;
  for (int64_t i = 0; i < T; ++i) {
    const int64_t z_pad = std::max<int64_t>(0, std::min<int64_t>(2 * period - i, wlen));
    int best = 0;
    double best_v = -std::numeric_limits<double>::infinity();
    for (int j = 0; j < wlen; ++j) {
      double v = txwt[j];
      if (j >= z_pad) v += r.cumscore[static_cast<size_t>(i + w_lo + j)];
      if (j == 0 || v > best_v) {  // np.argmax: the first maximum
        best_v = v;
        best = j;
      }
    }
    r.cumscore[static_cast<size_t>(i)] = ls[static_cast<size_t>(i)] + (wlen ? best_v : 0.0);
    if (first_beat && ls[static_cast<size_t>(i)] < 0.01 * ls_max) {
      backlink[static_cast<size_t>(i)] = -1;
    } else {
      backlink[static_cast<size_t>(i)] = wlen ? i + w_lo + best : -1;
      first_beat = false;
    }
  }
  const std::vector<double>& cs = r.cumscore;

  // Last beat: the last local maximum (x[i] > x[i-1], x[i] >= x[i+1], edges padded by copies)
  // whose doubled score exceeds the median of the local maxima.
  std::vector<char> is_max(static_cast<size_t>(T), 0);
  std::vector<double> maxima;
  for (int64_t i = 0; i < T; ++i) {
    const double prev = cs[static_cast<size_t>(i > 0 ? i - 1 : 0)];
    const double next = cs[static_cast<size_t>(i + 1 < T ? i + 1 : i)];
    if (cs[static_cast<size_t>(i)] > prev && cs[static_cast<size_t>(i)] >= next) {
      is_max[static_cast<size_t>(i)] = 1;
      maxima.push_back(cs[static_cast<size_t>(i)]);
    }
  }
  const double med = median(maxima);
  int64_t last = -1;
  for (int64_t i = T - 1; i >= 0; --i) {
    const double v = is_max[static_cast<size_t>(i)] ? cs[static_cast<size_t>(i)] * 2.0 : 0.0;
    if (v > med) {
      last = i;
      break;
    }
  }
  if (last < 0) return r;
  std::vector<int64_t> beats{last};
  while (backlink[static_cast<size_t>(beats.back())] >= 0) beats.push_back(backlink[static_cast<size_t>(beats.back())]);
  std::reverse(beats.begin(), beats.end());

  // Trim: smooth the beats' local scores with hann(5) = [0, .5, 1, .5, 0]; keep
  // beats[first valid : last valid] (exclusive end, as librosa).
  const size_t nb = beats.size();
  std::vector<double> smooth(nb, 0.0);
  for (size_t i = 0; i < nb; ++i) {
    double s = ls[static_cast<size_t>(beats[i])];
    if (i > 0) s += 0.5 * ls[static_cast<size_t>(beats[i - 1])];
    if (i + 1 < nb) s += 0.5 * ls[static_cast<size_t>(beats[i + 1])];
    smooth[i] = s;
  }
  double threshold = 0.0;
  if (c.trim) {
    double sq = 0.0;
    for (double v : smooth) sq += v * v;
    threshold = 0.5 * std::sqrt(sq / static_cast<double>(nb));
  }
  int64_t first_valid = -1, last_valid = -1;
  for (size_t i = 0; i < nb; ++i) {
    if (smooth[i] > threshold) {
      if (first_valid < 0) first_valid = static_cast<int64_t>(i);
      last_valid = static_cast<int64_t>(i);
    }
  }
  if (first_valid >= 0) r.frames.assign(beats.begin() + first_valid, beats.begin() + last_valid);
  r.times.resize(r.frames.size());
  for (size_t i = 0; i < r.frames.size(); ++i)
    r.times[i] = static_cast<double>(r.frames[i]) * tc.hop_length / tc.sample_rate;
  return r;
}

}  // namespace m2d

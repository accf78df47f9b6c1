#include "audio/mel.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <cmath>
#include <string>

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

constexpr double kSlaneyHzPerMel = 200.0 / 3.0;
constexpr double kSlaneyMinLogHz = 1000.0;

double hz_to_mel(double f, bool htk) {
  if (htk) return 2595.0 * std::log10(1.0 + f / 700.0);
  const double min_log_mel = kSlaneyMinLogHz / kSlaneyHzPerMel;
  const double logstep = std::log(6.4) / 27.0;
  if (f >= kSlaneyMinLogHz) return min_log_mel + std::log(f / kSlaneyMinLogHz) / logstep;
  return f / kSlaneyHzPerMel;
}

double mel_to_hz(double m, bool htk) {
  if (htk) return 700.0 * (std::pow(10.0, m / 2595.0) - 1.0);
  const double min_log_mel = kSlaneyMinLogHz / kSlaneyHzPerMel;
  const double logstep = std::log(6.4) / 27.0;
  if (m >= min_log_mel) return kSlaneyMinLogHz * std::exp(logstep * (m - min_log_mel));
  return kSlaneyHzPerMel * m;
}

void check(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "mel: " + what);
}

}  // namespace

std::vector<double> mel_frequencies(int n, double fmin, double fmax, bool htk) {
  const double lo = hz_to_mel(fmin, htk), hi = hz_to_mel(fmax, htk);
  std::vector<double> out(static_cast<size_t>(n));
  const double step = n > 1 ? (hi - lo) / (n - 1) : 0.0;  // np.linspace
  for (int i = 0; i < n; ++i) out[i] = mel_to_hz(i + 1 == n && n > 1 ? hi : lo + i * step, htk);
  return out;
}

MelSpectrogram::MelSpectrogram(const MelConfig& c) : config_(c), fft_(std::max(2, c.n_fft)) {
  check(c.sample_rate > 0, "sample_rate = " + std::to_string(c.sample_rate) + " Hz is not > 0");
  check(c.n_fft >= 2, "n_fft = " + std::to_string(c.n_fft) + " is not >= 2");
  check(c.hop_length > 0, "hop_length = " + std::to_string(c.hop_length) + " is not > 0");
  check(c.n_mels > 0 && c.n_mels <= c.n_fft / 2, "n_mels = " + std::to_string(c.n_mels) + " is not within (0, n_fft/2]");
  check(c.power > 0 && std::isfinite(c.power), "power = " + std::to_string(c.power) + " is not > 0");
  const double nyquist = c.sample_rate / 2.0;
  const double fmax = c.fmax == 0 ? nyquist : c.fmax;
  check(c.fmin >= 0 && c.fmin < fmax, "fmin = " + std::to_string(c.fmin) + " Hz is not within [0, fmax)");
  check(fmax <= nyquist, "fmax = " + std::to_string(c.fmax) + " Hz is above the Nyquist frequency " + std::to_string(nyquist));

  // scipy.signal.get_window('hann', n_fft, fftbins=True): general_cosine on linspace(-pi, pi, n+1).
  window_.resize(static_cast<size_t>(c.n_fft));
  for (int i = 0; i < c.n_fft; ++i) {
    const double fac = -M_PI + i * (2.0 * M_PI / c.n_fft);
    window_[i] = static_cast<float>(0.5 + 0.5 * std::cos(fac));
  }

  // librosa.filters.mel, weights rounded to float32 before and after the Slaney normalisation,
  // exactly as its float32 `weights` array is filled and then scaled in place.
  const int n_bins = c.n_fft / 2 + 1;
  const bool htk = c.scale == MelScale::htk;
  const std::vector<double> mel_f = mel_frequencies(c.n_mels + 2, c.fmin, fmax, htk);
  const double bin_hz = 1.0 / (c.n_fft * (1.0 / c.sample_rate));  // np.fft.rfftfreq
  band_lo_.resize(static_cast<size_t>(c.n_mels));
  band_hi_.resize(static_cast<size_t>(c.n_mels));
  band_offset_.resize(static_cast<size_t>(c.n_mels));
  for (int m = 0; m < c.n_mels; ++m) {
    const double fd0 = mel_f[m + 1] - mel_f[m], fd1 = mel_f[m + 2] - mel_f[m + 1];
    const double enorm = c.norm == MelNorm::slaney ? 2.0 / (mel_f[m + 2] - mel_f[m]) : 1.0;
    std::vector<float> row(static_cast<size_t>(n_bins));
    int lo = n_bins, hi = 0;
    for (int k = 0; k < n_bins; ++k) {
      const double f = k * bin_hz;
      const double lower = -(mel_f[m] - f) / fd0;
      const double upper = (mel_f[m + 2] - f) / fd1;
      float w = static_cast<float>(std::max(0.0, std::min(lower, upper)));
      if (c.norm == MelNorm::slaney) w = static_cast<float>(static_cast<double>(w) * enorm);
      row[k] = w;
      if (w != 0.f) {
        lo = std::min(lo, k);
        hi = k + 1;
      }
    }
    if (hi <= lo) lo = hi = 0;  // an empty band (n_mels too large for n_fft): all zero, like librosa
    band_lo_[m] = lo;
    band_hi_[m] = hi;
    band_offset_[m] = weights_.size();
    weights_.insert(weights_.end(), row.begin() + lo, row.begin() + hi);
  }
}

int64_t MelSpectrogram::frames_for(int64_t n) const {
  if (config_.center) return 1 + n / config_.hop_length;
  return n >= config_.n_fft ? 1 + (n - config_.n_fft) / config_.hop_length : 0;
}

Matrix MelSpectrogram::filter_bank() const {
  Matrix fb;
  fb.rows = config_.n_mels;
  fb.cols = config_.n_fft / 2 + 1;
  fb.data.assign(static_cast<size_t>(fb.rows * fb.cols), 0.f);
  for (int m = 0; m < config_.n_mels; ++m)
    for (int k = band_lo_[m]; k < band_hi_[m]; ++k)
      fb.data[static_cast<size_t>(m * fb.cols + k)] = weights_[band_offset_[m] + static_cast<size_t>(k - band_lo_[m])];
  return fb;
}

Matrix MelSpectrogram::compute(const float* y, int64_t n, int threads) const {
  if (threads < 1) throw Error(Status::bad_argument, "mel: threads = " + std::to_string(threads) + " is not >= 1");
  const int n_fft = config_.n_fft, hop = config_.hop_length, n_mels = config_.n_mels;
  const int n_bins = n_fft / 2 + 1;
  const int64_t frames = frames_for(n);
  const int64_t pad = config_.center ? n_fft / 2 : 0;
  const bool power2 = config_.power == 2.f;
  Matrix out;
  out.rows = n_mels;
  out.cols = frames;
  out.data.assign(static_cast<size_t>(n_mels) * static_cast<size_t>(frames), 0.f);
  float* dst = out.data.data();
  // Per-thread buffers made before the parallel region: an allocation failure must throw here,
  // not inside OpenMP (where an exception terminates the process).
  std::vector<FftBuffer> ins, specs;
  std::vector<std::vector<float>> pws(static_cast<size_t>(threads), std::vector<float>(static_cast<size_t>(n_bins)));
  for (int i = 0; i < threads; ++i) {
    ins.emplace_back(static_cast<size_t>(n_fft));
    specs.emplace_back(2 * static_cast<size_t>(n_bins));
  }
#pragma omp parallel num_threads(threads)
  {
    const size_t me = static_cast<size_t>(this_thread());
    FftBuffer& in = ins[me];
    FftBuffer& spec = specs[me];
    std::vector<float>& pw = pws[me];
#pragma omp for schedule(static)
    for (int64_t t = 0; t < frames; ++t) {
      const int64_t start = t * hop - pad;  // first sample of the frame in y (may be < 0)
      float* frame = in.data();
      for (int i = 0; i < n_fft; ++i) {
        const int64_t j = start + i;
        frame[i] = (j >= 0 && j < n) ? window_[i] * y[j] : 0.f;
      }
      fft_.forward(frame, spec.data());
      const float* s = spec.data();
      for (int k = 0; k < n_bins; ++k) {
        const float re = s[2 * k], im = s[2 * k + 1];
        const float p2 = re * re + im * im;
        pw[k] = power2 ? p2 : std::pow(std::sqrt(p2), config_.power);
      }
      for (int m = 0; m < n_mels; ++m) {
        const float* w = weights_.data() + band_offset_[m];
        const float* p = pw.data() + band_lo_[m];
        const int len = band_hi_[m] - band_lo_[m];
        double acc = 0.0;
        for (int k = 0; k < len; ++k) acc += static_cast<double>(w[k]) * p[k];
        dst[static_cast<size_t>(m) * static_cast<size_t>(frames) + static_cast<size_t>(t)] = static_cast<float>(acc);
      }
    }
  }
  return out;
}

}  // namespace m2d

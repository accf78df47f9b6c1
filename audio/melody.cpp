// Predominant melody; see melody.h and docs/melody.md.
#include "audio/melody.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "audio/fft.h"
#include "audio/melody_kernels.h"
#include "common/error.h"

namespace m2d {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "melody: " + what);
}

std::string num(double v) {
  std::string s = std::to_string(v);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + m));
}

constexpr int kWeightSteps = 64;

}  // namespace

struct MelodyExtractor::Impl {
  explicit Impl(int n_fft) : fft(n_fft) {}
  RealFft fft;
  std::vector<float> window;  // [n_fft] periodic Hann
  int n_bins = 0;             // salience grid size
  std::vector<double> log2_h_grid;  // [n_harmonics + 1]: log2(h) in grid steps
  std::vector<float> weight;        // cos^2 weight by distance, kWeightSteps entries per grid step
};

MelodyExtractor::MelodyExtractor(const MelodyConfig& c) : config_(c) {
  require(c.sample_rate > 0, "sample_rate = " + std::to_string(c.sample_rate) + " must be > 0");
  require(c.n_fft >= 64, "n_fft = " + std::to_string(c.n_fft) + " must be >= 64");
  require(c.hop_length > 0, "hop_length = " + std::to_string(c.hop_length) + " must be > 0");
  require(c.fmin > 0, "fmin = " + num(c.fmin) + " Hz must be > 0");
  require(c.fmax > c.fmin, "fmax = " + num(c.fmax) + " Hz must be > fmin = " + num(c.fmin) + " Hz");
  require(c.fmax < c.sample_rate / 2.f, "fmax = " + num(c.fmax) + " Hz must be below sample_rate/2");
  require(c.bin_cents > 0, "bin_cents must be > 0");
  require(c.n_harmonics >= 1, "n_harmonics must be >= 1");
  require(c.harmonic_weight > 0 && c.harmonic_weight <= 1, "harmonic_weight = " + num(c.harmonic_weight) + " must be in (0, 1]");
  require(c.peak_floor_db > 0, "peak_floor_db must be > 0");
  require(c.n_candidates >= 1, "n_candidates must be >= 1");
  require(c.max_peaks >= 1, "max_peaks must be >= 1");
  require(c.jump_penalty >= 0, "jump_penalty must be >= 0");
  require(c.octave_bonus >= 0, "octave_bonus must be >= 0");
  require(c.voiced_near_max_db >= 0, "voiced_near_max_db must be >= 0");
  impl_ = std::make_unique<Impl>(c.n_fft);
  impl_->window.resize(c.n_fft);
  for (int i = 0; i < c.n_fft; ++i)
    impl_->window[i] = static_cast<float>(0.5 - 0.5 * std::cos(2 * M_PI * i / c.n_fft));
  impl_->n_bins = 1 + static_cast<int>(std::floor(1200.0 * std::log2(c.fmax / c.fmin) / c.bin_cents));
  impl_->log2_h_grid.resize(c.n_harmonics + 1);
  for (int h = 1; h <= c.n_harmonics; ++h) impl_->log2_h_grid[h] = 1200.0 * std::log2(static_cast<double>(h)) / c.bin_cents;
  const int spread = static_cast<int>(std::floor(100.0 / c.bin_cents));
  impl_->weight.resize(static_cast<size_t>(spread + 1) * kWeightSteps + 1);
  for (size_t i = 0; i < impl_->weight.size(); ++i) {
    const double semis = static_cast<double>(i) / kWeightSteps * c.bin_cents / 100.0;
    const double cw = semis < 1 ? std::cos(semis * M_PI / 2) : 0.0;
    impl_->weight[i] = static_cast<float>(cw * cw);
  }
}

MelodyExtractor::~MelodyExtractor() = default;

void melody_power_magnitude(const float* spec, int n, float* pw, float* mag) {
  int k = 0;
#if defined(__SSE2__)
  for (; k + 4 <= n; k += 4) {
    const __m128 a = _mm_loadu_ps(spec + 2 * k), b = _mm_loadu_ps(spec + 2 * k + 4);  // re0 im0 re1 im1 | re2 ...
    const __m128 re = _mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0)), im = _mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1));
    const __m128 p = _mm_add_ps(_mm_mul_ps(re, re), _mm_mul_ps(im, im));  // no FMA: the reference rounds twice
    _mm_storeu_ps(pw + k, p);
    _mm_storeu_ps(mag + k, _mm_sqrt_ps(p));
  }
#endif
  melody_power_magnitude_ref(spec + 2 * k, n - k, pw + k, mag + k);
}

Melody MelodyExtractor::compute(const float* y, int64_t n, int threads) const {
  require(threads >= 1, "threads = " + std::to_string(threads) + " must be >= 1");
  require(n >= 0 && (n == 0 || y), "no samples given");
  const MelodyConfig& c = config_;
  const int n_fft = c.n_fft, hop = c.hop_length, half = n_fft / 2, n_spec = n_fft / 2 + 1;
  const int n_frames = static_cast<int>(1 + n / hop);
  const int nb = impl_->n_bins, m_cand = c.n_candidates;
  const double hz_per_bin = static_cast<double>(c.sample_rate) / n_fft;
  const double semis_per_grid = c.bin_cents / 100.0;
  const int spread = static_cast<int>(std::floor(100.0 / c.bin_cents));  // grid steps in a semitone

  Melody out;
  out.hop_seconds = static_cast<double>(hop) / c.sample_rate;
  out.f0_hz.assign(n_frames, 0.f);
  out.voiced.assign(n_frames, 0);
  std::vector<int> cand(static_cast<size_t>(n_frames) * m_cand, -1);        // grid index per candidate
  std::vector<float> cand_sal(static_cast<size_t>(n_frames) * m_cand, 0.f);  // its salience
  std::vector<double> energy(n_frames, 0.0);

#pragma omp parallel num_threads(threads)
  {
    FftBuffer frame(n_fft), spec(2 * static_cast<size_t>(n_spec));
    std::vector<float> pw(n_spec), mag(n_spec), sal(nb), fund(nb);
    std::vector<double> pk_f, pk_a;
    std::vector<int> order;
    // Dynamic chunks: the structure may run beside the melody (phrase/song.cpp), so one thread
    // can be slower than the other; every frame writes only its own slots, so the result is the
    // same for any schedule.
#pragma omp for schedule(dynamic, 64)
    for (int t = 0; t < n_frames; ++t) {
      const int64_t start = static_cast<int64_t>(t) * hop - half;
      // Samples outside the signal are zeros; the ones inside, one product each (the loop
      // vectorises: every lane is its own sample, so the bits are those of one at a time).
      const int i0 = static_cast<int>(std::clamp<int64_t>(-start, 0, n_fft));
      const int i1 = static_cast<int>(std::clamp<int64_t>(n - start, i0, n_fft));
      float* fr = frame.data();
      const float* win = impl_->window.data();
      std::fill(fr, fr + i0, 0.f);
      for (int i = i0; i < i1; ++i) fr[i] = y[start + i] * win[i];
      std::fill(fr + i1, fr + n_fft, 0.f);
      impl_->fft.forward(fr, spec.data());
      // Power and magnitude per bin (four bins at a time), then the energy summed bin by bin in
      // the serial order.
      melody_power_magnitude(spec.data(), n_spec, pw.data(), mag.data());
      double e = 0, peak_max = 0;
      for (int k = 0; k < n_spec; ++k) e += pw[k];
      energy[t] = e;
      pk_f.clear();
      pk_a.clear();
      const int k_max = std::min(n_spec - 2, static_cast<int>(c.peak_max_hz / hz_per_bin));
      int d_at = -1;  // the bin whose log magnitude `d_prev` holds (a peak two bins back shares it)
      double d_prev = 0;
      for (int k = 1; k <= k_max; ++k) {
        if (!(mag[k] > mag[k - 1] && mag[k] >= mag[k + 1])) continue;
        // Parabolic interpolation of log magnitude: a Hann main lobe is close to a parabola there.
        const double a = d_at == k - 1 ? d_prev : std::log(mag[k - 1] + 1e-12);
        const double b = std::log(mag[k] + 1e-12), d = std::log(mag[k + 1] + 1e-12);
        d_at = k + 1;
        d_prev = d;
        const double den = a - 2 * b + d;
        const double off = den != 0 ? 0.5 * (a - d) / den : 0;
        pk_f.push_back((k + off) * hz_per_bin);
        pk_a.push_back(std::exp(b - 0.25 * (a - d) * off));
        peak_max = std::max(peak_max, pk_a.back());
      }
      std::fill(sal.begin(), sal.end(), 0.f);
      std::fill(fund.begin(), fund.end(), 0.f);
      const double floor_amp = peak_max * std::pow(10.0, -c.peak_floor_db / 20.0);
      // The strongest max_peaks peaks only: weaker ones add little salience and cost as much.
      order.clear();
      for (size_t p = 0; p < pk_f.size(); ++p)
        if (pk_a[p] >= floor_amp && pk_f[p] >= c.fmin * 0.5) order.push_back(static_cast<int>(p));
      if (static_cast<int>(order.size()) > c.max_peaks) {
        std::nth_element(order.begin(), order.begin() + c.max_peaks, order.end(),
                         [&](int a, int b) { return pk_a[a] > pk_a[b] || (pk_a[a] == pk_a[b] && a < b); });
        order.resize(c.max_peaks);
        std::sort(order.begin(), order.end());
      }
      for (int p : order) {
        double w = pk_a[p];
        const double cb1 = 1200.0 * std::log2(pk_f[p] / c.fmin) / c.bin_cents;  // grid position of f
        for (int h = 1; h <= c.n_harmonics; ++h, w *= c.harmonic_weight) {
          const double cb = cb1 - impl_->log2_h_grid[h];  // grid position of f/h
          if (cb < -spread) break;  // f/h only falls further with h
          const int lo = std::max(0, static_cast<int>(std::ceil(cb - spread + 1e-9)));
          const int hi = std::min(nb - 1, static_cast<int>(std::floor(cb + spread - 1e-9)));
          // cos^2 of the distance in semitones times pi/2, from a table (kWeightSteps per grid step)
          const float wf = static_cast<float>(w);
          const float* table = impl_->weight.data();
          if (h == 1) {
            for (int g = lo; g <= hi; ++g) {
              const float add = wf * table[static_cast<int>(std::abs(g - cb) * kWeightSteps + 0.5)];
              sal[g] += add;
              fund[g] += add;
            }
          } else {
            for (int g = lo; g <= hi; ++g) sal[g] += wf * table[static_cast<int>(std::abs(g - cb) * kWeightSteps + 0.5)];
          }
        }
      }
      // The frame's best salience peaks that have a fundamental of their own.
      int* cd = &cand[static_cast<size_t>(t) * m_cand];
      float* cs = &cand_sal[static_cast<size_t>(t) * m_cand];
      int found = 0;
      for (int g = 0; g < nb; ++g) {
        const float s = sal[g];
        if (s <= 0 || (g > 0 && sal[g - 1] >= s) || (g + 1 < nb && sal[g + 1] > s)) continue;
        if (c.require_fundamental && !(fund[g] > 0)) continue;
        // insertion into the top-m list, kept sorted by salience (ties: lower pitch first)
        int pos = found < m_cand ? found : m_cand;
        while (pos > 0 && cs[pos - 1] < s) --pos;
        if (pos >= m_cand) continue;
        const int last = std::min(found, m_cand - 1);
        for (int q = last; q > pos; --q) { cd[q] = cd[q - 1]; cs[q] = cs[q - 1]; }
        cd[pos] = g;
        cs[pos] = s;
        found = std::min(found + 1, m_cand);
      }
    }
  }
  if (n_frames == 0) return out;

  // Viterbi over the candidates: score = log(salience / frame max) - jump_penalty * semitones.
  // A frame without candidates carries the previous path (its one pseudo-candidate costs nothing).
  const double neg = -std::numeric_limits<double>::infinity();
  std::vector<double> score(m_cand), prev(m_cand);
  std::vector<int> back(static_cast<size_t>(n_frames) * m_cand, 0);
  auto obs = [&](int t, int q) {
    const float* cs = &cand_sal[static_cast<size_t>(t) * m_cand];
    if (cand[static_cast<size_t>(t) * m_cand + q] < 0) return q == 0 && cand[static_cast<size_t>(t) * m_cand] < 0 ? 0.0 : neg;
    const int g = cand[static_cast<size_t>(t) * m_cand + q];
    return std::log(cs[q] / cs[0] + 1e-3) + c.octave_bonus * g * c.bin_cents / 1200.0;
  };
  for (int q = 0; q < m_cand; ++q) prev[q] = obs(0, q);
  for (int t = 1; t < n_frames; ++t) {
    const int* cd = &cand[static_cast<size_t>(t) * m_cand];
    const int* pd = &cand[static_cast<size_t>(t - 1) * m_cand];
    for (int q = 0; q < m_cand; ++q) {
      const double o = obs(t, q);
      if (o == neg) { score[q] = neg; continue; }
      double best = neg;
      int arg = 0;
      for (int r = 0; r < m_cand; ++r) {
        if (prev[r] == neg) continue;
        const double jump = (cd[q] >= 0 && pd[r] >= 0) ? std::abs(cd[q] - pd[r]) * semis_per_grid : 0.0;
        const double v = prev[r] - c.jump_penalty * jump;
        if (v > best) { best = v; arg = r; }
      }
      score[q] = best + o;
      back[static_cast<size_t>(t) * m_cand + q] = arg;
    }
    std::swap(score, prev);
  }
  int q = static_cast<int>(std::max_element(prev.begin(), prev.end()) - prev.begin());
  std::vector<int> path(n_frames);
  for (int t = n_frames - 1; t >= 0; --t) {
    path[t] = q;
    if (t > 0) q = back[static_cast<size_t>(t) * m_cand + q];
  }

  // Voicing: the tracked salience against the song's own distribution (log domain), and silence.
  std::vector<double> ls(n_frames);
  std::vector<double> voiced_ls;
  const double e_max = *std::max_element(energy.begin(), energy.end());
  const double e_floor = e_max * std::pow(10.0, c.silence_db / 10.0);
  for (int t = 0; t < n_frames; ++t) {
    const size_t i = static_cast<size_t>(t) * m_cand + path[t];
    const int g = cand[i];
    ls[t] = g >= 0 ? std::log(cand_sal[i] + 1e-9) : neg;
    if (g >= 0) {
      out.f0_hz[t] = static_cast<float>(c.fmin * std::pow(2.0, g * c.bin_cents / 1200.0));
      if (energy[t] > e_floor && e_max > 0) voiced_ls.push_back(ls[t]);
    }
  }
  if (voiced_ls.empty()) return out;
  const double med = median_of(voiced_ls);
  double var = 0, mean = 0;
  for (double v : voiced_ls) mean += v;
  mean /= voiced_ls.size();
  for (double v : voiced_ls) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / voiced_ls.size());
  // A steady, clean melody has almost no spread, so the relative rule alone would drop about half
  // of it; frames close to the song's strongest salience are voiced in any case.
  const double near_max = *std::max_element(voiced_ls.begin(), voiced_ls.end()) - c.voiced_near_max_db / 20.0 * std::log(10.0);
  const double thr = std::min(med + c.voicing_threshold * sd, near_max);
  for (int t = 0; t < n_frames; ++t)
    out.voiced[t] = (cand[static_cast<size_t>(t) * m_cand + path[t]] >= 0 && energy[t] > e_floor && ls[t] > thr) ? 1 : 0;
  return out;
}

std::vector<TimeSpan> melody_rests(const Melody& m, double min_seconds) {
  std::vector<TimeSpan> out;
  const size_t n = m.voiced.size();
  size_t k = 0;
  while (k < n) {
    if (m.voiced[k]) { ++k; continue; }
    size_t e = k;
    while (e < n && !m.voiced[e]) ++e;
    const TimeSpan s{m.time(k), m.time(e)};
    if (s.end - s.start >= min_seconds - 1e-9) out.push_back(s);
    k = e;
  }
  return out;
}

std::vector<TimeSpan> melody_long_tones(const Melody& m, const std::vector<double>& beat_times, double cents,
                                        double min_seconds) {
  std::vector<TimeSpan> out;
  auto beat_len = [&](double t0, double t1) {
    if (beat_times.size() < 2) return min_seconds;
    // Median inter-beat interval of the beats around the stretch (at least two intervals).
    auto lo = std::lower_bound(beat_times.begin(), beat_times.end(), t0);
    auto hi = std::upper_bound(beat_times.begin(), beat_times.end(), t1);
    if (lo != beat_times.begin()) --lo;
    if (hi != beat_times.end()) ++hi;
    if (hi - lo < 3) {
      lo = std::max(beat_times.begin(), lo - 1);
      hi = std::min(beat_times.end(), hi + 1);
    }
    std::vector<double> d;
    for (auto it = lo + 1; it < hi; ++it) d.push_back(*it - *(it - 1));
    return d.empty() ? min_seconds : median_of(d);
  };
  const size_t n = m.f0_hz.size();
  size_t k = 0;
  while (k < n) {
    if (!m.voiced[k] || !(m.f0_hz[k] > 0)) { ++k; continue; }
    double lo_c = 1200 * std::log2(m.f0_hz[k]), hi_c = lo_c;
    size_t e = k + 1;
    while (e < n && m.voiced[e] && m.f0_hz[e] > 0) {
      const double cc = 1200 * std::log2(m.f0_hz[e]);
      const double nlo = std::min(lo_c, cc), nhi = std::max(hi_c, cc);
      if (nhi - nlo > 2 * cents) break;
      lo_c = nlo;
      hi_c = nhi;
      ++e;
    }
    const TimeSpan s{m.time(k), m.time(e)};
    if (s.end - s.start >= beat_len(s.start, s.end) - 1e-9) out.push_back(s);
    k = e;
  }
  return out;
}

}  // namespace m2d

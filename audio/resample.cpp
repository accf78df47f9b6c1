#include "audio/resample.h"

#include <soxr.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "audio/resample_kernels.h"
#include "common/error.h"
#include "kernels/cpu_features.h"

namespace m2d {
namespace detail {

float dot_f32_ref(const float* a, const float* b, size_t n) {
  float s = 0.f;
#pragma omp simd reduction(+ : s)
  for (size_t i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

}  // namespace detail

namespace {

// resampy 0.4.2 kaiser_best (its data/kaiser_best.npz, made by scripts/create_filter.py).
constexpr int kZeroCrossings = 50;
constexpr int kTableBits = 13;
constexpr double kRolloff = 0.917347;
constexpr double kKaiserBeta = 12.9846;
// Above this many distinct output phases the per-phase weight table would outgrow a few MB;
// such ratios (e.g. 44101 Hz) take the direct path.
constexpr int64_t kMaxPhases = 4096;
constexpr size_t kBatch = 8192;  // outputs per parallel batch

double bessel_i0(double x) {
  // Power series; for x <= 15 it converges to double precision in < 60 terms.
  const double q = x * x / 4.0;
  double term = 1.0, sum = 1.0;
  for (int k = 1; k < 500; ++k) {
    term *= q / (static_cast<double>(k) * k);
    sum += term;
    if (term < sum * 1e-17) break;
  }
  return sum;
}

double sinc(double x) {
  if (x == 0.0) return 1.0;
  const double px = M_PI * x;
  return std::sin(px) / px;
}

}  // namespace

const char* resampler_name(ResamplerKind kind) {
  return kind == ResamplerKind::soxr ? "soxr" : "kaiser_best";
}

ResamplerKind parse_resampler(const std::string& name) {
  if (name == "kaiser_best") return ResamplerKind::kaiser_best;
  if (name == "soxr") return ResamplerKind::soxr;
  throw Error(Status::bad_argument, "resampler '" + name + "' is not one of kaiser_best, soxr");
}

struct Resampler::Kaiser {
  int64_t p = 1, q = 1;  // sr_out/sr_in = p/q, reduced
  double sample_ratio = 1, scale = 1, time_increment = 1;
  int num_table = 1 << kTableBits;
  int index_step = 0;
  size_t nwin = 0;                 // table length: zeros * num_table + 1
  double i0_beta = 1;
  std::vector<double> win, delta;  // direct path only: [nwin] right wing and its forward differences
  bool polyphase = false;
  int left = 0, right = 0;         // output t reads x[n-left+1 .. n+right], n = floor(t*q/p)
  std::vector<float> weights;      // polyphase: [p][left+right]
  std::vector<float> buf;          // x[buf_start ..], zeros before 0 (and after the end, at finish)
  int64_t buf_start = 0;
  int64_t t_next = 0;
  float (*dot)(const float*, const float*, size_t) = detail::dot_f32_ref;

  // Table entry j: rolloff * sinc(rolloff * linspace(0, zeros, nwin)[j]) * kaiser(2 nwin - 1)[nwin - 1 + j],
  // scaled by the ratio when downsampling. The polyphase path needs only the entries its phases
  // touch, so the table is built whole only for the direct path.
  double win_at(size_t j) const {
    if (j >= nwin) return 0.0;
    const double n = static_cast<double>(nwin - 1);
    const double x = j + 1 == nwin ? static_cast<double>(kZeroCrossings) : static_cast<double>(j) * (kZeroCrossings / n);
    const double r = static_cast<double>(j) / n;
    const double taper = bessel_i0(kKaiserBeta * std::sqrt(std::max(0.0, 1.0 - r * r))) / i0_beta;
    double w = taper * (kRolloff * sinc(kRolloff * x));
    if (sample_ratio < 1) w = sample_ratio * w;
    return w;
  }

  int64_t n_of(int64_t t) const {
    if (polyphase) return (t / p) * q + ((t % p) * q) / p;
    return static_cast<int64_t>(static_cast<double>(t) * time_increment);
  }

  void build(int sr_in, int sr_out) {
    const int64_t g = std::gcd(static_cast<int64_t>(sr_in), static_cast<int64_t>(sr_out));
    p = sr_out / g;
    q = sr_in / g;
    sample_ratio = static_cast<double>(sr_out) / sr_in;
    scale = std::min(1.0, sample_ratio);
    time_increment = 1.0 / sample_ratio;
    index_step = static_cast<int>(scale * num_table);
    nwin = static_cast<size_t>(num_table) * kZeroCrossings + 1;
    i0_beta = bessel_i0(kKaiserBeta);
    const int taps = static_cast<int>(nwin / static_cast<size_t>(index_step)) + 1;
    polyphase = p <= kMaxPhases;
    if (polyphase) {
      left = right = 0;
      // First pass: the wing lengths per phase; second: the weights at a common layout.
      auto wing = [&](double frac, int* count, std::vector<double>* w) {
        const double index_frac = frac * num_table;
        const int offset = static_cast<int>(index_frac);
        const double eta = index_frac - offset;
        const int imax = static_cast<int>((static_cast<int64_t>(nwin) - offset) / index_step);
        *count = imax;
        if (w) {
          w->resize(static_cast<size_t>(imax));
          for (int i = 0; i < imax; ++i) {
            const size_t k = static_cast<size_t>(offset) + static_cast<size_t>(i) * index_step;
            const double wk = win_at(k);
            (*w)[i] = wk + eta * (k + 1 < nwin ? win_at(k + 1) - wk : 0.0);
          }
        }
      };
      for (int64_t ph = 0; ph < p; ++ph) {
        const double frac = scale * (static_cast<double>((ph * q) % p) / static_cast<double>(p));
        int l = 0, r = 0;
        wing(frac, &l, nullptr);
        wing(scale - frac, &r, nullptr);
        left = std::max(left, l);
        right = std::max(right, r);
      }
      const size_t width = static_cast<size_t>(left + right);
      weights.assign(static_cast<size_t>(p) * width, 0.f);
      std::vector<double> wl, wr;
      for (int64_t ph = 0; ph < p; ++ph) {
        const double frac = scale * (static_cast<double>((ph * q) % p) / static_cast<double>(p));
        int l = 0, r = 0;
        wing(frac, &l, &wl);
        wing(scale - frac, &r, &wr);
        float* w = weights.data() + static_cast<size_t>(ph) * width;
        for (int i = 0; i < l; ++i) w[left - 1 - i] = static_cast<float>(wl[i]);
        for (int k = 0; k < r; ++k) w[left + k] = static_cast<float>(wr[k]);
      }
#if M2D_HAS_AVX2
      if (cpu_supports(Isa::avx2)) dot = detail::dot_f32_avx2;
#endif
    } else {
      win.resize(nwin);
      delta.resize(nwin);
      for (size_t j = 0; j < nwin; ++j) win[j] = win_at(j);
      for (size_t j = 0; j + 1 < nwin; ++j) delta[j] = win[j + 1] - win[j];
      delta[nwin - 1] = 0.0;
      left = taps + 1;
      right = taps + 1;
    }
    buf.assign(static_cast<size_t>(left - 1), 0.f);
    buf_start = -(left - 1);
  }

  // One output by resampy's loop itself (direct path).
  float direct(int64_t t) const {
    const double time_register = static_cast<double>(t) * time_increment;
    const int64_t n = static_cast<int64_t>(time_register);
    const int64_t nwin = static_cast<int64_t>(this->nwin);
    auto x = [&](int64_t g) -> double {
      const int64_t k = g - buf_start;
      return (k >= 0 && k < static_cast<int64_t>(buf.size())) ? buf[static_cast<size_t>(k)] : 0.0;
    };
    double y = 0;
    double frac = scale * (time_register - static_cast<double>(n));
    double index_frac = frac * num_table;
    int64_t offset = static_cast<int64_t>(index_frac);
    double eta = index_frac - static_cast<double>(offset);
    int64_t imax = std::min(n + 1, (nwin - offset) / index_step);
    for (int64_t i = 0; i < imax; ++i) {
      const size_t k = static_cast<size_t>(offset + i * index_step);
      y += (win[k] + eta * delta[k]) * x(n - i);
    }
    frac = scale - frac;
    index_frac = frac * num_table;
    offset = static_cast<int64_t>(index_frac);
    eta = index_frac - static_cast<double>(offset);
    const int64_t kmax = (nwin - offset) / index_step;  // zeros past the end stand for resampy's bound
    for (int64_t k = 0; k < kmax; ++k) {
      const size_t j = static_cast<size_t>(offset + k * index_step);
      y += (win[j] + eta * delta[j]) * x(n + k + 1);
    }
    return static_cast<float>(y);
  }

  // Computes outputs t_next .. t_end-1 (all inputs they read are in buf) into dst.
  void run(int64_t t_end, std::vector<float>& dst, int threads) {
    if (t_end <= t_next) return;
    const size_t base = dst.size();
    dst.resize(base + static_cast<size_t>(t_end - t_next));
    float* out = dst.data() + base;
    const int64_t t0 = t_next;
    const size_t width = static_cast<size_t>(left + right);
    const int64_t count = t_end - t0;
#pragma omp parallel for num_threads(threads) schedule(static) if (count > 4096)
    for (int64_t i = 0; i < count; ++i) {
      const int64_t t = t0 + i;
      if (polyphase) {
        const int64_t start = n_of(t) - left + 1 - buf_start;
        out[i] = dot(weights.data() + static_cast<size_t>(t % p) * width, buf.data() + start, width);
      } else {
        out[i] = direct(t);
      }
    }
    t_next = t_end;
    // Keep only what later outputs can still read.
    const int64_t keep_from = n_of(t_next) - left + 1;
    if (keep_from > buf_start) {
      const size_t drop = static_cast<size_t>(std::min<int64_t>(keep_from - buf_start, static_cast<int64_t>(buf.size())));
      buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(drop));
      buf_start += static_cast<int64_t>(drop);
    }
  }
};

struct Resampler::Soxr {
  soxr_t s = nullptr;
  std::vector<float> out;
  ~Soxr() {
    if (s) soxr_delete(s);
  }
};

Resampler::Resampler(const ResamplerConfig& config) : config_(config) {
  if (config.sample_rate_in <= 0 || config.sample_rate_out <= 0) {
    throw Error(Status::bad_argument, "resample: rates " + std::to_string(config.sample_rate_in) + " -> " +
                                          std::to_string(config.sample_rate_out) + " Hz are not both > 0");
  }
  if (config.threads < 1) {
    throw Error(Status::bad_argument, "resample: threads = " + std::to_string(config.threads) + " is not >= 1");
  }
  if (config.kind == ResamplerKind::kaiser_best) {
    kaiser_ = std::make_unique<Kaiser>();
    kaiser_->build(config.sample_rate_in, config.sample_rate_out);
  } else {
    soxr_ = std::make_unique<Soxr>();
    soxr_error_t err = nullptr;
    soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
    soxr_quality_spec_t quality = soxr_quality_spec(SOXR_VHQ, 0);
    soxr_runtime_spec_t runtime = soxr_runtime_spec(1);
    soxr_->s = soxr_create(config.sample_rate_in, config.sample_rate_out, 1, &err, &io, &quality, &runtime);
    if (!soxr_->s || err) throw Error(Status::internal, std::string("resample: soxr_create failed: ") + (err ? err : "?"));
    soxr_->out.resize(kBatch * 4);
  }
}

Resampler::~Resampler() = default;

void Resampler::push(const float* src, size_t n, std::vector<float>& dst) {
  if (finished_) throw Error(Status::internal, "resample: push after finish");
  n_in_ += static_cast<int64_t>(n);
  const int64_t limit = n_in_ * config_.sample_rate_out / config_.sample_rate_in;
  if (kaiser_) {
    Kaiser& k = *kaiser_;
    k.buf.insert(k.buf.end(), src, src + n);
    const int64_t avail_end = k.buf_start + static_cast<int64_t>(k.buf.size());  // first missing input
    // Largest t with n(t) + right < avail_end, found by stepping from an estimate.
    int64_t t_end = k.t_next;
    const int64_t need = avail_end - k.right;  // n(t) must be < need
    if (need > 0) {
      t_end = static_cast<int64_t>(static_cast<double>(need) * k.sample_ratio);
      while (t_end > k.t_next && k.n_of(t_end - 1) >= need) --t_end;
      while (k.n_of(t_end) < need) ++t_end;
    }
    t_end = std::min(t_end, limit);
    k.run(t_end, dst, config_.threads);
    n_out_ = k.t_next;
  } else {
    size_t consumed = 0;
    while (consumed < n) {
      size_t idone = 0, odone = 0;
      soxr_error_t err = soxr_process(soxr_->s, src + consumed, n - consumed, &idone, soxr_->out.data(),
                                      soxr_->out.size(), &odone);
      if (err) throw Error(Status::internal, std::string("resample: soxr: ") + err);
      const size_t take = static_cast<size_t>(std::min<int64_t>(static_cast<int64_t>(odone), limit - n_out_));
      dst.insert(dst.end(), soxr_->out.data(), soxr_->out.data() + take);
      n_out_ += static_cast<int64_t>(take);
      consumed += idone;
      if (idone == 0 && odone == 0) break;
    }
  }
}

void Resampler::finish(std::vector<float>& dst) {
  if (finished_) return;
  finished_ = true;
  const int64_t total = n_in_ * config_.sample_rate_out / config_.sample_rate_in;
  if (kaiser_) {
    Kaiser& k = *kaiser_;
    k.buf.insert(k.buf.end(), static_cast<size_t>(k.right + 1), 0.f);
    k.run(total, dst, config_.threads);
    n_out_ = k.t_next;
  } else {
    for (;;) {
      size_t odone = 0;
      soxr_error_t err = soxr_process(soxr_->s, nullptr, 0, nullptr, soxr_->out.data(), soxr_->out.size(), &odone);
      if (err) throw Error(Status::internal, std::string("resample: soxr: ") + err);
      if (odone == 0) break;
      const size_t take = static_cast<size_t>(std::max<int64_t>(0, std::min<int64_t>(static_cast<int64_t>(odone), total - n_out_)));
      dst.insert(dst.end(), soxr_->out.data(), soxr_->out.data() + take);
      n_out_ += static_cast<int64_t>(take);
    }
    if (n_out_ < total) {
      dst.insert(dst.end(), static_cast<size_t>(total - n_out_), 0.f);
      n_out_ = total;
    }
  }
}

std::vector<float> resample(const float* src, size_t n, const ResamplerConfig& config) {
  Resampler r(config);
  std::vector<float> out;
  out.reserve(static_cast<size_t>(static_cast<double>(n) * config.sample_rate_out / config.sample_rate_in) + 16);
  r.push(src, n, out);
  r.finish(out);
  return out;
}

}  // namespace m2d

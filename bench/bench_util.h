// m2d-bench's plumbing: timing (median of repeats after a warm-up), the report (table or JSON)
// and a conv2d call set up once (packed weights, per-thread scratch) and run on T threads.
#pragma once

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/cpu_features.h"

namespace m2d {

struct Timing {
  double median = 0, best = 0;  // ms
  std::vector<double> samples;  // every timed run, ms
};

// Wall time, or with cpu_clock this thread's CPU time: on a loaded host a descheduled thread's
// wait is not the code's cost. Only meaningful with --threads 1 (other threads aren't counted).
inline double now_ms(bool cpu_clock) {
  timespec ts;
  clock_gettime(cpu_clock ? CLOCK_THREAD_CPUTIME_ID : CLOCK_MONOTONIC, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

template <class Body>
Timing time_ms(int repeat, Body&& body, bool cpu_clock = false, int warmup = 1) {
  for (int w = 0; w < warmup; ++w) body();  // warm-up: first-touch pages, caches, OpenMP threads
  std::vector<double> ms(static_cast<size_t>(repeat));
  for (double& t : ms) {
    const double t0 = now_ms(cpu_clock);
    body();
    t = now_ms(cpu_clock) - t0;
  }
  std::vector<double> samples = ms;
  std::sort(ms.begin(), ms.end());
  return {ms[size_t(repeat / 2)], ms.front(), samples};
}

// time_ms with an untimed step before each run (warm-up included), e.g. a cache flush.
template <class Prep, class Body>
Timing time_ms_prepared(int repeat, Prep&& prep, Body&& body, bool cpu_clock = false) {
  prep();
  body();
  std::vector<double> ms(static_cast<size_t>(repeat));
  for (double& t : ms) {
    prep();
    const double t0 = now_ms(cpu_clock);
    body();
    t = now_ms(cpu_clock) - t0;
  }
  std::vector<double> samples = ms;
  std::sort(ms.begin(), ms.end());
  return {ms[size_t(repeat / 2)], ms.front(), samples};
}

struct BenchRow {
  std::string name;
  double ms;        // median; per phrase for graph/ entries
  double best_ms;   // the fastest run (the host is shared: the best shows what the code can do)
  double flops;     // per timed call (graph: per batch)
  double gflops;    // 0: computed from ms and flops
  int per;          // graph: batch size (ms and flops are divided by it); kernels: 1
  std::string variant;
  int threads;
  Isa isa;
  std::vector<double> samples_ms = {};  // every timed run, divided by `per` like ms
  double peak = 0;  // GFLOP/s this row's % of peak is against; 0: the report's (the FMA peak)
};

class BenchReport {
 public:
  explicit BenchReport(bool json) : json_(json) {
    if (!json_) std::printf("%-60s %9s %9s %8s %6s %6s\n", "name", "ms", "best ms", "GFLOP/s", "%peak", "best%");
  }
  void set_peak(double gflops) { peak_ = gflops; }
  void add(BenchRow r) {
    if (r.gflops == 0 && r.ms > 0) r.gflops = r.flops / r.per / (r.ms * 1e-3) * 1e-9;
    const double peak = r.peak > 0 ? r.peak : peak_;
    const double pct = peak > 0 ? 100.0 * r.gflops / peak : 0;
    const double best_gflops = r.best_ms > 0 ? r.flops / r.per / (r.best_ms * 1e-3) * 1e-9 : r.gflops;
    const double best_pct = peak > 0 ? 100.0 * best_gflops / peak : 0;
    if (json_) {
      nlohmann::json o = {{"name", r.name}, {"ms", r.ms}, {"best_ms", r.best_ms}, {"gflops", r.gflops}, {"pct_peak", pct},
                          {"best_gflops", best_gflops}, {"best_pct_peak", best_pct},
                          {"threads", r.threads}, {"isa", isa_name(r.isa)}};
      if (!r.variant.empty()) o["variant"] = r.variant;
      if (r.flops > 0) o["flops"] = r.flops / r.per;
      if (r.per > 1) o["batch"] = r.per;
      if (!r.samples_ms.empty()) o["samples_ms"] = r.samples_ms;
      rows_.push_back(o);
    } else {
      std::printf("%-60s %9.4f %9.4f %8.1f %5.1f%% %5.1f%%\n", r.name.c_str(), r.ms, r.best_ms, r.gflops, pct,
                  best_pct);
      std::fflush(stdout);
    }
  }
  void finish() {
    if (json_) std::printf("%s\n", rows_.dump(1).c_str());
  }

 private:
  bool json_;
  double peak_ = 0;
  nlohmann::json rows_ = nlohmann::json::array();
};

struct FreeFloats {
  void operator()(float* p) const { std::free(p); }
};
using BenchBuffer = std::unique_ptr<float[], FreeFloats>;
inline BenchBuffer bench_buffer(size_t floats, float value = 0.f) {
  const size_t bytes = (floats * sizeof(float) + 63) / 64 * 64 + 64;
  BenchBuffer b(static_cast<float*>(std::aligned_alloc(64, bytes)));
  for (size_t i = 0; i < floats; ++i) b[i] = value + float(i % 97) * 1e-3f;
  return b;
}

// Evicts every cache level: writes then reads a buffer larger than this host's L3 (Zen 5: 32 MiB
// per CCD). Used untimed before the "cold" conv2d entries, which see what the graph sees at
// batch 1: weights streamed from DRAM (E holds 98 MB of fp32 weights, read once per phrase).
class CacheFlusher {
 public:
  explicit CacheFlusher(size_t bytes = size_t(96) << 20) : floats_(bytes / sizeof(float)), buf_(bench_buffer(floats_)) {}
  void flush() {
    float* p = buf_.get();
    for (size_t i = 0; i < floats_; i += 16) p[i] += 1.f;
  }

 private:
  size_t floats_;
  BenchBuffer buf_;
};

// One conv2d layer (bias + ReLU epilogue; the residual adds one stream, measured in the graph).
class BenchConv2d {
 public:
  BenchConv2d(const Conv2dVariant& v, const Conv2dShape& s, int threads)
      : v_(v), s_(s), threads_(threads),
        src_(bench_buffer(size_t(s.n) * s.c_in * s.h * s.w, 0.1f)),
        dst_(bench_buffer(size_t(s.n) * s.c_out * s.out_h() * s.out_w())),
        bias_(bench_buffer(size_t(s.c_out), 0.01f)) {
    const size_t k = size_t(s.c_in) * s.kh * s.kw;
    BenchBuffer oihw = bench_buffer(size_t(s.c_out) * k, -0.05f);
    packed_floats_ = conv2d_packed_floats(v, s);
    packed_ = bench_buffer(packed_floats_);
    conv2d_pack(v, s, oihw.get(), packed_.get());
    scratch_stride_ = (conv2d_scratch_floats(v, s) + 15) / 16 * 16;
    scratch_ = bench_buffer(scratch_stride_ * size_t(threads) + 16);
  }
  // Brings src (the previous layer's output in the graph, cached there) back after a flush.
  void warm_src() {
    const float* p = src_.get();
    float sum = 0;
    for (size_t i = 0; i < src_floats_; i += 16) sum += p[i];
    sink_ = sum;
  }
  size_t weight_bytes() const { return packed_floats_ * sizeof(float); }
  void run() {
    const Conv2dArgs a{src_.get(), packed_.get(), bias_.get(), nullptr, dst_.get(), Activation::relu};
#pragma omp parallel num_threads(threads_)
    {
      const int t = omp_get_thread_num();
      v_.run(s_, a, ThreadSplit{t, omp_get_num_threads()}, scratch_.get() + scratch_stride_ * size_t(t));
    }
  }

 private:
  const Conv2dVariant& v_;
  Conv2dShape s_;
  int threads_;
  BenchBuffer src_, dst_, bias_, packed_, scratch_;
  size_t scratch_stride_ = 0, packed_floats_ = 0;
  size_t src_floats_ = size_t(s_.n) * s_.c_in * s_.h * s_.w;
  volatile float sink_ = 0;
};

}  // namespace m2d

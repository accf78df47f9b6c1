#include "bench/bench_int8.h"

#include <omp.h>

#include <algorithm>

#include "kernels/gemm_int8/gemm_int8.h"
#include "kernels/peak/fma_peak.h"

namespace m2d {

double int8_peak_gops(int threads, bool cpu_clock) {
  if (!gemm_int8_fast_available()) return 0;
  double best = 0;
#if M2D_HAS_AVX512VNNI
  for (int rep = 0; rep < 40; ++rep) {
    double ops = 0;
    const double t0 = now_ms(cpu_clock);
#pragma omp parallel num_threads(threads) reduction(+ : ops)
    {
      float sink = 0;
      ops += int8_peak_avx512vnni(200000, &sink);
      if (sink == 12345.f) std::fprintf(stderr, " ");
    }
    best = std::max(best, ops / ((now_ms(cpu_clock) - t0) * 1e-3) * 1e-9);
  }
#else
  (void)threads, (void)cpu_clock;
#endif
  return best;
}

namespace {

// A layer's int8 weights from a constant fp32 weight (as the bf16 entries), inputs >= 0.
struct Int8Weights {
  std::vector<int8_t> packed;
  std::vector<int32_t> w_sum;
  std::vector<float> dequant;
  Int8Weights(int rows, int64_t k, bool linear) {
    std::vector<float> w(size_t(rows) * size_t(k), -0.05f), scale(static_cast<size_t>(rows));
    std::vector<int8_t> w8(w.size());
    int8_quantize_rows(rows, k, w.data(), w8.data(), scale.data());
    packed.resize(linear ? linear_int8_packed_bytes(int(k), rows) : gemm_int8_packed_bytes(rows, k));
    w_sum.resize(size_t(rows));
    if (linear) linear_int8_pack(int(k), rows, w8.data(), packed.data(), w_sum.data());
    else gemm_int8_pack(rows, k, w8.data(), packed.data(), w_sum.data());
    for (float s : scale) dequant.push_back(s / 255.f);
  }
};

}  // namespace

void run_int8_benches(BenchReport& report, const std::regex& filter,
                      const std::vector<std::pair<std::string, Conv2dShape>>& convs,
                      const std::vector<std::pair<std::string, LinearShape>>& linears, const std::vector<int>& batches,
                      int threads, int repeat, bool cpu_clock, double peak) {
  if (!gemm_int8_fast_available()) return;
  const Isa isa = Isa::avx512;
  for (int batch : batches) {
    for (const auto& [layer, shape] : convs) {
      Conv2dShape s = shape;
      s.n = batch;
      const std::string name = "conv2d/" + layer + "/bs" + std::to_string(batch) + "/gemm_conv_int8_avx512vnni";
      if (!std::regex_search(name, filter)) continue;
      const GemmConvGeom g = conv2d_gemm_geom(s);
      const Int8Weights w(g.c_out, g.k(), false);
      BenchBuffer src = bench_buffer(size_t(g.n) * g.c_in * g.h * g.w, 0.1f), bias = bench_buffer(size_t(g.c_out), 0.01f);
      BenchBuffer dst = bench_buffer(size_t(g.n) * g.c_out * g.out_h * g.out_w);
      const size_t stride = (gemm_int8_scratch_floats(g) + 15) / 16 * 16;
      BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
      const GemmInt8Args a{src.get(), 255.f, 0, w.packed.data(), w.w_sum.data(), w.dequant.data(), bias.get(),
                           nullptr, dst.get(), Activation::relu};
      const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        {
          const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
          gemm_conv_int8(g, a, split, scratch.get() + stride * size_t(split.index));
        }
      }, cpu_clock);
      report.add({name, t.median, t.best, 2 * double(s.macs()), 0, 1, "gemm_conv_int8_avx512vnni", threads, isa, {}, peak});
    }
    for (const auto& [layer, shape] : linears) {
      const LinearShape s{batch, shape.in, shape.out};
      const std::string name = "linear/" + layer + "/bs" + std::to_string(batch) + "/linear_int8_panels_avx512vnni";
      if (!std::regex_search(name, filter)) continue;
      const Int8Weights w(s.out, s.in, true);
      BenchBuffer src = bench_buffer(size_t(batch) * s.in, 0.1f), bias = bench_buffer(size_t(s.out));
      BenchBuffer dst = bench_buffer(size_t(batch) * s.out);
      const size_t stride = (linear_int8_scratch_floats(s.in) + 15) / 16 * 16;
      BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
      const LinearInt8Args a{src.get(), 127.f, kInt8SignedZeroPoint, w.packed.data(), w.w_sum.data(), w.dequant.data(),
                             bias.get(), nullptr, dst.get(), Activation::relu};
      const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        {
          const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
          linear_int8_panels(s, a, split, scratch.get() + stride * size_t(split.index));
        }
      }, cpu_clock);
      report.add({name, t.median, t.best, 2 * double(s.macs()), 0, 1, "linear_int8_panels_avx512vnni", threads, isa, {},
                  peak});
    }
  }
}

}  // namespace m2d

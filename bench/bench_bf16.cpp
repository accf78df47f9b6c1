#include "bench/bench_bf16.h"

#include <omp.h>

#include <algorithm>

#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/linear_bf16/linear_bf16.h"
#include "kernels/peak/fma_peak.h"

namespace m2d {

double bf16_peak_gflops(int threads, bool cpu_clock) {
  if (!gemm_bf16_fast_available()) return 0;
  double best = 0;
#if M2D_HAS_AVX512BF16
  for (int rep = 0; rep < 40; ++rep) {
    double flops = 0;
    const double t0 = now_ms(cpu_clock);
#pragma omp parallel num_threads(threads) reduction(+ : flops)
    {
      float sink = 0;
      flops += bf16_peak_avx512bf16(400000, &sink);
      if (sink == 12345.f) std::fprintf(stderr, " ");
    }
    best = std::max(best, flops / ((now_ms(cpu_clock) - t0) * 1e-3) * 1e-9);
  }
#else
  (void)threads, (void)cpu_clock;
#endif
  return best;
}

namespace {

// One layer on the bf16 engine, split across the threads as the fast backend runs it.
Timing time_bf16_gemm(const GemmConvGeom& g, int threads, int repeat, bool cpu_clock) {
  const int64_t k = g.k();
  std::vector<float> w(size_t(g.c_out) * size_t(k), -0.05f);
  std::vector<uint16_t> packed(gemm_bf16_packed_elems(g.c_out, k));
  gemm_bf16_pack_oihw(g.c_out, k, w.data(), packed.data());
  BenchBuffer src = bench_buffer(size_t(g.n) * g.c_in * g.h * g.w, 0.1f), bias = bench_buffer(size_t(g.c_out), 0.01f);
  BenchBuffer dst = bench_buffer(size_t(g.n) * g.c_out * g.out_h * g.out_w);
  const size_t stride = (gemm_bf16_scratch_floats(g) + 15) / 16 * 16;
  BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
  const GemmBf16Args a{src.get(), packed.data(), bias.get(), nullptr, dst.get(), Activation::relu};
  return time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
    {
      const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
      gemm_conv_bf16(g, a, split, scratch.get() + stride * size_t(split.index));
    }
  }, cpu_clock);
}

}  // namespace

void run_bf16_benches(BenchReport& report, const std::regex& filter,
                      const std::vector<std::pair<std::string, Conv2dShape>>& convs,
                      const std::vector<std::pair<std::string, LinearShape>>& linears, const std::vector<int>& batches,
                      int threads, int repeat, bool cpu_clock, double peak) {
  if (!gemm_bf16_fast_available()) return;
  const Isa isa = Isa::avx512;
  for (int batch : batches) {
    for (const auto& [layer, shape] : convs) {
      Conv2dShape s = shape;
      s.n = batch;
      const std::string name = "conv2d/" + layer + "/bs" + std::to_string(batch) + "/gemm_conv_bf16_avx512bf16";
      if (std::regex_search(name, filter)) {
        const Timing t = time_bf16_gemm(conv2d_gemm_geom(s), threads, repeat, cpu_clock);
        report.add({name, t.median, t.best, 2 * double(s.macs()), 0, 1, "gemm_conv_bf16_avx512bf16", threads, isa, {}, peak});
      }
      // The 3x3 stride-1 layers also on the bf16 Winograd engine (what a bf16 model runs them on);
      // GFLOP/s of the direct convolution's multiply-adds, as the fp32 Winograd entries count them.
      const WinogradTile tile = winograd_bf16_tile_for(s);
      const std::string wname = "conv2d/" + layer + "/bs" + std::to_string(batch) + "/winograd_bf16_avx512bf16";
      if (tile == WinogradTile::none || !std::regex_search(wname, filter)) continue;
      std::vector<float> w(size_t(s.c_out) * s.c_in * 9, -0.05f);
      std::vector<uint16_t> packed(winograd_bf16_packed_elems(tile, s.c_out, s.c_in));
      winograd_bf16_pack_oihw(tile, s.c_out, s.c_in, w.data(), packed.data());
      BenchBuffer src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
      BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.h * s.w);
      const size_t stride = (winograd_bf16_scratch_floats(tile, s) + 15) / 16 * 16;
      BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
      const GemmBf16Args a{src.get(), packed.data(), bias.get(), nullptr, dst.get(), Activation::relu};
      const Timing tw = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        {
          const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
          conv2d_bf16_winograd(tile, s, a, split, scratch.get() + stride * size_t(split.index));
        }
      }, cpu_clock);
      report.add({wname, tw.median, tw.best, 2 * double(s.macs()), 0, 1, "winograd_bf16_avx512bf16", threads, isa, {}, peak});
    }
    for (const auto& [layer, shape] : linears) {
      const LinearShape s{batch, shape.in, shape.out};
      const std::string name = "linear/" + layer + "/bs" + std::to_string(batch) + "/linear_bf16_panels_avx512bf16";
      if (!std::regex_search(name, filter)) continue;
      std::vector<float> w(size_t(s.out) * size_t(s.in), -0.05f);
      std::vector<uint16_t> packed(linear_bf16_packed_elems(s.in, s.out));
      linear_bf16_pack_out_in(s.in, s.out, w.data(), packed.data());
      BenchBuffer src = bench_buffer(size_t(batch) * s.in, 0.1f), bias = bench_buffer(size_t(s.out));
      BenchBuffer dst = bench_buffer(size_t(batch) * s.out);
      const size_t stride = (linear_bf16_scratch_floats(s.in) + 15) / 16 * 16;
      BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
      const LinearBf16Args a{src.get(), packed.data(), bias.get(), nullptr, dst.get(), Activation::relu};
      const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        {
          const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
          linear_bf16_panels(s, a, split, scratch.get() + stride * size_t(split.index));
        }
      }, cpu_clock);
      report.add({name, t.median, t.best, 2 * double(s.macs()), 0, 1, "linear_bf16_panels_avx512bf16", threads, isa, {},
                  peak});
    }
  }
}

}  // namespace m2d

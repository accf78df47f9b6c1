// m2d-bench: every kernel variant on the paper graph's shapes (bench/shapes/*.txt) and the
// graph itself, with median times, GFLOP/s and the share of an FMA peak measured here, now.
//   m2d-bench [--json] [--filter REGEX] [--threads N] [--isa scalar|avx2|avx512] [--repeat N] [--warmup N]
//             [--batch 1,8] [--model FILE] [--shapes DIR] [--backend fast,onednn] [--cold]
//             [--precision fp32|bf16|int8]
//   m2d-bench --serve [--threads N] [--isa ...] [--model FILE] [--backend B] [--precision P]
// --precision bf16: the graph entries on a model loaded for bf16 (same names; variant fast/bf16),
// plus peak/bf16/avx512_bf16 and the bf16 engine's per-layer entries (bench/bench_bf16.h);
// --precision int8 likewise with peak/int8/avx512_vnni and the int8 kernels' (bench/bench_int8.h).
// --cold: every conv2d entry also after a cache flush (name/cold) and conv2d-sum/E/bsN per phrase.
// conv2d-sum/E/bsN/VARIANT sums one variant over E (when it takes every layer); .../selected sums
// per layer the variant conv2d_select picks, which is what the graph runs.
// --backend: the graph entries run on each backend listed (named graph/EP/bs8/onednn for one
// that is not fast); onednn also adds every conv2d / ConvTranspose2d entry through oneDNN
// (conv2d/E.s2.conv2/bs8/onednn), after m2d's own kernel entries, which always run.
// Names paste back into --filter: conv2d/E.s2.conv2/bs8/conv2d_f32_nchw_gemm_avx512, graph/EP/bs8.
// Graph entries report ms per phrase (the batch's time / batch).
// --serve: no table; the graph entries on request over stdin/stdout (bench/bench_serve.h), for
// bench/compare.py.
#include <omp.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_bf16.h"
#include "bench/bench_int8.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "bench/bench_graph.h"
#include "bench/bench_onednn.h"
#include "bench/bench_serve.h"
#include "bench/bench_small.h"
#include "bench/bench_util.h"
#include "bench/bench_widen.h"
#include "common/error.h"
#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"
#include "kernels/linear/linear_pack.h"
#include "kernels/cpu_features.h"
#include "kernels/peak/fma_peak.h"
#include "kernels/winograd/winograd_deconv.h"
#include "nets/exec.h"
#include "tools/tool_main.h"

namespace m2d {
namespace {

struct Conv2dLine {
  std::string name;
  Conv2dShape shape;
  int count;
};

std::vector<Conv2dLine> read_conv2d_shapes(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(Status::io_error, path + ": cannot open (pass --shapes DIR with encoder_conv2d.txt)");
  std::vector<Conv2dLine> lines;
  std::string text;
  int number = 0;
  while (std::getline(in, text)) {
    ++number;
    if (text.empty() || text[0] == '#') continue;
    std::istringstream f(text);
    Conv2dLine l;
    int k = 0;
    l.shape.n = 1;
    if (!(f >> l.name >> l.shape.c_in >> l.shape.h >> l.shape.w >> l.shape.c_out >> k >> l.shape.stride >>
          l.shape.pad >> l.count))
      throw Error(Status::bad_file, path + ":" + std::to_string(number) +
                                        ": expected 'name c_in h w c_out k stride pad count'");
    l.shape.kh = l.shape.kw = k;
    conv2d_validate(l.shape, (path + ":" + std::to_string(number)).c_str());
    lines.push_back(l);
  }
  return lines;
}

// Whitespace-separated numeric columns after the name; '#' lines and blank lines skipped.
std::vector<std::pair<std::string, std::vector<int>>> read_table(const std::string& path, size_t columns) {
  std::ifstream in(path);
  if (!in) throw Error(Status::io_error, path + ": cannot open (pass --shapes DIR)");
  std::vector<std::pair<std::string, std::vector<int>>> rows;
  std::string text;
  int number = 0;
  while (std::getline(in, text)) {
    ++number;
    if (text.empty() || text[0] == '#') continue;
    std::istringstream f(text);
    std::string name;
    std::vector<int> v(columns);
    f >> name;
    for (int& x : v) f >> x;
    if (!f) throw Error(Status::bad_file, path + ":" + std::to_string(number) + ": expected a name and " +
                                              std::to_string(columns) + " integers");
    rows.emplace_back(name, v);
  }
  return rows;
}

double fma_peak_gflops(Isa isa, int threads, bool cpu_clock) {
  const int64_t iters = isa == Isa::scalar ? 2000000 : 400000;
  double best = 0;
  for (int rep = 0; rep < 40; ++rep) {
    double flops = 0;
    const double t0 = now_ms(cpu_clock);
#pragma omp parallel num_threads(threads) reduction(+ : flops)
    {
      float sink = 0;
      flops += fma_peak(isa, iters, &sink);
      if (sink == 12345.f) std::fprintf(stderr, " ");
    }
    const double s = (now_ms(cpu_clock) - t0) * 1e-3;
    best = std::max(best, flops / s * 1e-9);
  }
  return best;
}

}  // namespace
}  // namespace m2d

int main(int argc, char** argv) {
  using namespace m2d;
  CLI::App app{"m2d-bench: kernels and graph on the paper shapes"};
  bool json = false;
  std::string filter = ".*", isa_text, model_path, shapes_dir = M2D_BENCH_SHAPES_DIR, batches_text = "1,8";
  int threads = 2, repeat = 15, warmup = 1;
  app.add_flag("--json", json, "print a JSON array instead of a table");
  app.add_option("--filter", filter, "only entries whose name matches this regular expression");
  app.add_option("--threads", threads, "threads per kernel call (default 2)")->check(CLI::Range(1, 256));
  app.add_option("--isa", isa_text, "scalar | avx2 | avx512 (default: the best this CPU runs)");
  app.add_option("--repeat", repeat, "timed runs per entry; the median is reported")->check(CLI::Range(1, 100000));
  app.add_option("--warmup", warmup, "untimed runs before each graph entry's timed ones (default 1)")
      ->check(CLI::Range(0, 100000));
  app.add_option("--batch", batches_text, "batch sizes for the kernel entries, comma-separated");
  app.add_option("--model", model_path, "weight file for the graph entries (default: random paper model)");
  app.add_option("--shapes", shapes_dir, "folder with the shape lists");
  bool cpu_clock = false, cold = false;
  app.add_flag("--cold", cold, "conv2d entries also with flushed caches (weights from DRAM), and per-phrase sums");
  std::string backends_text = "fast";
  app.add_option("--backend", backends_text, "fast | reference | onednn, or a list: fast,onednn")->capture_default_str();
  app.add_flag("--cpu-clock", cpu_clock, "time with the thread's CPU clock (a loaded host; --threads 1 only)");
  std::string precision_text = "fp32";
  app.add_option("--precision", precision_text, "fp32 | bf16 | int8 (docs/precision.md)")->capture_default_str();
  bool serve = false;
  app.add_flag("--serve", serve,
               "serve the graph entries on request: 'NAME REPEAT WARMUP' lines in, one JSON line each out "
               "(bench/bench_serve.h); the first --backend");
  tool::add_version_flag(app, "m2d-bench", {kWeightFile});
  return tool::run_main("m2d-bench", app, argc, argv, [&] {
  try {
    // --isa X measures this machine as one that stops at X: the cap must hold before the first
    // best_isa() (it decides how the models' layers are packed, e.g. the Winograd layouts, which
    // only an AVX-512 CPU gets), so it goes through M2D_MAX_ISA, read once per process.
    if (!isa_text.empty()) {
      parse_isa(isa_text.c_str());  // a bad name fails here, before the cap is set
      ::setenv("M2D_MAX_ISA", isa_text.c_str(), 1);
    }
    const Isa isa = isa_text.empty() ? best_isa() : parse_isa(isa_text.c_str());
    if (!cpu_supports(isa))
      throw Error(Status::unsupported, std::string("--isa ") + isa_name(isa) + ": this CPU (or M2D_MAX_ISA) stops at " +
                                           isa_name(best_isa()));
    std::vector<Backend> backends;
    bool with_onednn = false;
    {
      std::stringstream ss(backends_text);
      std::string item;
      while (std::getline(ss, item, ',')) {
        backends.push_back(parse_backend(item));  // onednn in a build without it: Error(unsupported)
        with_onednn = with_onednn || backends.back() == Backend::onednn;
      }
    }
    std::vector<int> batches;
    {
      std::stringstream ss(batches_text);
      std::string item;
      while (std::getline(ss, item, ',')) {
        const int b = std::atoi(item.c_str());
        if (b < 1) throw Error(Status::bad_argument, "--batch: '" + item + "' is not a batch size >= 1");
        batches.push_back(b);
      }
    }
    if (backends.empty()) throw Error(Status::bad_argument, "--backend: no backend named");
    const Precision precision = parse_precision(precision_text);
    if (!precision_runs(precision)) std::fprintf(stderr, "m2d-bench: %s\n", precision_fallback_message(precision).c_str());
    if (serve) {
      GraphBench graph(model_path, isa, threads, backends.front(), precision);
      serve_graph_benches(graph, std::cin, std::cout);
      return 0;
    }
    const std::regex re(filter);
    BenchReport report(json);
    const double peak = fma_peak_gflops(isa, threads, cpu_clock);
    report.set_peak(peak);
    report.add({std::string("peak/fma/") + isa_name(isa), 0, 0, 0, peak, 1, "", threads, isa});
    double peak_bf16 = 0;
    if (precision == Precision::bf16 && precision_runs(precision)) {
      peak_bf16 = bf16_peak_gflops(threads, cpu_clock);
      report.add({"peak/bf16/avx512_bf16", 0, 0, 0, peak_bf16, 1, "", threads, isa, {}, peak_bf16});
    }
    double peak_int8 = 0;
    if (precision == Precision::int8 && gemm_int8_fast_available()) {
      peak_int8 = int8_peak_gops(threads, cpu_clock);
      report.add({"peak/int8/avx512_vnni", 0, 0, 0, peak_int8, 1, "", threads, isa, {}, peak_int8});
    }

    // ---- conv2d on every encoder shape, every variant of the chosen ISA ----
    // With --cold each entry runs again after a cache flush (src re-read, as the graph's previous
    // layer leaves it cached; weights from DRAM), and conv2d-sum/E/bsN[/cold] adds the medians x
    // the layer counts per phrase: the per-layer figure that graph/EP/bsN should be compared with.
    const auto lines = read_conv2d_shapes(shapes_dir + "/encoder_conv2d.txt");
    std::unique_ptr<CacheFlusher> flusher;
    if (cold) flusher = std::make_unique<CacheFlusher>();
    for (int batch : batches) {
      // Medians per (line, variant), for conv2d-sum/E/bsN/selected: per layer the variant the
      // graph runs (conv2d_select: the Winograd engine on its 3x3 layers, the GEMM engine else).
      std::map<std::pair<size_t, std::string>, std::pair<double, double>> medians;  // warm, cold
      for (const Conv2dVariant& v : conv2d_variants()) {
        if (v.isa != isa || !cpu_supports(v.isa)) continue;
        double sum_warm = 0, sum_cold = 0, sum_flops = 0;
        size_t matched = 0;
        for (size_t li = 0; li < lines.size(); ++li) {
          const Conv2dLine& l = lines[li];
          const std::string name = "conv2d/" + l.name + "/bs" + std::to_string(batch) + "/" + v.name;
          Conv2dShape s = l.shape;
          s.n = batch;
          if (!v.applies(s, nullptr) || !std::regex_search(name, re)) continue;
          ++matched;
          BenchConv2d bench(v, s, threads);
          const Timing t = time_ms(repeat, [&] { bench.run(); }, cpu_clock);
          report.add({name, t.median, t.best, double(s.macs()) * 2, 0, 1, v.name, threads, isa});
          sum_warm += t.median * l.count;
          sum_flops += double(s.macs()) * 2 * l.count;
          medians[{li, v.name}] = {t.median, t.median};
          if (!cold) continue;
          const Timing tc = time_ms_prepared(repeat, [&] { flusher->flush(); bench.warm_src(); }, [&] { bench.run(); },
                                             cpu_clock);
          report.add({name + "/cold", tc.median, tc.best, double(s.macs()) * 2, 0, 1, v.name, threads, isa});
          sum_cold += tc.median * l.count;
          medians[{li, v.name}].second = tc.median;
        }
        if (matched != lines.size()) continue;
        const std::string sum = "conv2d-sum/E/bs" + std::to_string(batch) + "/" + v.name;
        report.add({sum, sum_warm / batch, sum_warm / batch, sum_flops, 0, batch, v.name, threads, isa});
        if (cold) report.add({sum + "/cold", sum_cold / batch, sum_cold / batch, sum_flops, 0, batch, v.name, threads, isa});
      }
      double sel_warm = 0, sel_cold = 0, sel_flops = 0;
      bool complete = true;
      for (size_t li = 0; li < lines.size() && complete; ++li) {
        Conv2dShape s = lines[li].shape;
        s.n = batch;
        const auto it = medians.find({li, conv2d_select(s, isa).name});
        complete = it != medians.end();
        if (!complete) break;
        sel_warm += it->second.first * lines[li].count;
        sel_cold += it->second.second * lines[li].count;
        sel_flops += double(s.macs()) * 2 * lines[li].count;
      }
      if (complete) {
        const std::string sum = "conv2d-sum/E/bs" + std::to_string(batch) + "/selected";
        report.add({sum, sel_warm / batch, sel_warm / batch, sel_flops, 0, batch, "selected", threads, isa});
        if (cold) report.add({sum + "/cold", sel_cold / batch, sel_cold / batch, sel_flops, 0, batch, "selected", threads, isa});
      }
    }

    // ---- the stem fused with its max-pool, as the graph runs it on AVX-512 ----
#if M2D_HAS_AVX512
    for (int batch : batches)
      for (const Conv2dLine& l : lines) {
        Conv2dShape s = l.shape;
        s.n = batch;
        const Maxpool2dShape p{batch, s.c_out, s.out_h(), s.out_w(), 3, 2, 1};
        const std::string name = "conv2d/" + l.name + "+maxpool/bs" + std::to_string(batch) + "/conv2d_f32_mono_maxpool_avx512";
        if (isa != Isa::avx512 || !conv2d_mono_maxpool_applies(s, p, nullptr) || !std::regex_search(name, re)) continue;
        const int64_t k = int64_t(s.kh) * s.kw;
        BenchBuffer oihw = bench_buffer(size_t(s.c_out) * size_t(k), -0.05f), packed = bench_buffer(gemm_packed_floats(s.c_out, k));
        gemm_pack_oihw(s.c_out, k, oihw.get(), packed.get());
        BenchBuffer src = bench_buffer(size_t(batch) * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
        BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * p.out_h() * p.out_w());
        const size_t stride = (conv2d_mono_maxpool_scratch_floats(s) + 15) / 16 * 16;
        BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
        const Conv2dArgs a{src.get(), packed.get(), bias.get(), nullptr, dst.get(), Activation::relu};
        const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
          {
            const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
            conv2d_f32_mono_maxpool_avx512(s, a, split, scratch.get() + stride * size_t(split.index));
          }
        }, cpu_clock);
        report.add({name, t.median, t.best, 2 * double(s.macs()), 0, 1, "conv2d_f32_mono_maxpool_avx512", threads, isa});
      }
#endif

    // ---- ConvTranspose2d of D1 (phases on the GEMM engine; the 1x1-input layer as linear) ----
    for (int batch : batches)
      for (const auto& row : read_table(shapes_dir + "/decoder_conv_transpose2d.txt", 7)) {
        const std::vector<int>& v = row.second;
        const ConvTranspose2dShape s{batch, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
        const bool as_linear = s.h == 1 && s.w == 1 && s.pad == 0;
        // The k3 s1 p1 layers (D1.4, D1.6) also as the fast backend runs them: a Winograd 3x3 conv.
        const Conv2dShape ws{batch, s.c_in, s.h, s.w, s.c_out, 3, 3, 1, 1};
        const WinogradTile tile = winograd_tile_for(ws);
        const std::string wname = "conv_transpose2d/" + row.first + "/bs" + std::to_string(batch) +
                                  (tile == WinogradTile::f4x4 ? "/winograd43_f32_" : "/winograd_f32_") + isa_name(isa);
        if (s.k == 3 && s.stride == 1 && s.pad == 1 && tile != WinogradTile::none && std::regex_search(wname, re)) {
          BenchBuffer w = bench_buffer(size_t(s.c_in) * s.c_out * 9, -0.05f);
          BenchBuffer src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
          BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.out_h() * s.out_w());
          BenchBuffer packed = bench_buffer(winograd_packed_floats(tile, s.c_out, s.c_in));
          winograd_pack_transposed(tile, s.c_in, s.c_out, w.get(), packed.get());
          const size_t stride = (winograd_scratch_floats(tile, ws) + 15) / 16 * 16;
          BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
          const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
            {
              const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
              conv2d_f32_winograd(tile, isa, ws, {src.get(), packed.get(), bias.get(), nullptr, dst.get(), Activation::relu},
                                  split, scratch.get() + stride * size_t(split.index));
            }
          }, cpu_clock);
          report.add({wname, t.median, t.best, 2 * double(ws.macs()), 0, 1, "", threads, isa});
        }
        // The k4 s2 p1 layers on 8x8+ planes (D1.3, D1.5) also on the F(3x3, 2x2) engine the fast
        // backend runs them on; GFLOP/s count the phases' multiply-adds, as deconv_f32_phases'.
        const std::string sname = "conv_transpose2d/" + row.first + "/bs" + std::to_string(batch) + "/winograd_deconv_f32_" +
                                  isa_name(isa);
        if (winograd_deconv_applies(s, nullptr) && std::regex_search(sname, re)) {
          BenchBuffer w = bench_buffer(size_t(s.c_in) * s.c_out * 16, -0.05f);
          BenchBuffer src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
          BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.out_h() * s.out_w());
          BenchBuffer packed = bench_buffer(winograd_deconv_packed_floats(s.c_in, s.c_out));
          winograd_deconv_pack(s.c_in, s.c_out, w.get(), packed.get());
          const size_t stride = (winograd_deconv_scratch_floats(s) + 15) / 16 * 16;
          BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
          const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
            {
              const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
              conv_transpose2d_f32_winograd(isa, s, {src.get(), packed.get(), bias.get(), dst.get(), Activation::relu},
                                            split, scratch.get() + stride * size_t(split.index));
            }
          }, cpu_clock);
          report.add({sname, t.median, t.best, 2 * deconv_phase_macs(deconv_geom(s)), 0, 1, "", threads, isa});
        }
        const std::string name = "conv_transpose2d/" + row.first + "/bs" + std::to_string(batch) + "/" +
                                 (as_linear ? "linear_f32_panels_" : "deconv_f32_phases_") + isa_name(isa);
        if (!std::regex_search(name, re)) continue;
        const DeconvGeom d = deconv_geom(s);
        deconv_validate(d, name.c_str());
        const size_t wf = size_t(s.c_in) * s.c_out * s.k * s.k;
        BenchBuffer w = bench_buffer(wf, -0.05f), src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f);
        BenchBuffer bias = bench_buffer(size_t(s.c_out) * s.k * s.k, 0.01f);
        BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.out_h() * s.out_w());
        const size_t packed_floats = as_linear ? linear_packed_floats(s.c_in, s.c_out * s.k * s.k) : deconv_packed_floats(d);
        BenchBuffer packed = bench_buffer(packed_floats);
        if (as_linear) linear_pack_in_out(s.c_in, s.c_out * s.k * s.k, w.get(), packed.get());
        else deconv_pack(d, w.get(), packed.get());
        const size_t stride = (deconv_scratch_floats(d) + 15) / 16 * 16;
        BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
        const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
          {
            const ThreadSplit split{omp_get_thread_num(), omp_get_num_threads()};
            if (as_linear)
              linear_f32_panels(isa, {batch, s.c_in, s.c_out * s.k * s.k},
                                {src.get(), packed.get(), bias.get(), nullptr, dst.get(), Activation::relu}, split);
            else
              deconv_f32_phases(isa, d, src.get(), packed.get(), bias.get(), dst.get(), Activation::relu, split,
                                scratch.get() + stride * size_t(split.index));
          }
        }, cpu_clock);
        // Useful multiply-adds only: a stride-2 4x4 layer's cropped border taps are not counted.
        const double macs = as_linear ? double(batch) * s.c_in * s.c_out * s.k * s.k : deconv_phase_macs(d);
        report.add({name, t.median, t.best, 2 * macs, 0, 1, "", threads, isa});
      }

    // ---- Linear layers of P ----
    for (int batch : batches)
      for (const auto& row : read_table(shapes_dir + "/predictor_linear.txt", 3)) {
        const LinearShape s{batch, row.second[0], row.second[1]};
        const std::string name = "linear/" + row.first + "/bs" + std::to_string(batch) + "/linear_f32_panels_" + isa_name(isa);
        if (!std::regex_search(name, re)) continue;
        BenchBuffer w = bench_buffer(size_t(s.in) * s.out, -0.05f), src = bench_buffer(size_t(batch) * s.in, 0.1f);
        BenchBuffer bias = bench_buffer(size_t(s.out)), dst = bench_buffer(size_t(batch) * s.out);
        BenchBuffer packed = bench_buffer(linear_packed_floats(s.in, s.out));
        linear_pack_out_in(s.in, s.out, w.get(), packed.get());
        const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
          linear_f32_panels(isa, s, {src.get(), packed.get(), bias.get(), nullptr, dst.get(), Activation::relu},
                            ThreadSplit{omp_get_thread_num(), omp_get_num_threads()});
        }, cpu_clock);
        report.add({name, t.median, t.best, 2.0 * double(s.macs()), 0, 1, "", threads, isa});
      }

    // ---- the bf16 engine and the int8 kernels on E's and P's layers (bench_bf16.cpp, bench_int8.cpp) ----
    if (peak_bf16 > 0 || peak_int8 > 0) {
      std::vector<std::pair<std::string, Conv2dShape>> convs;
      for (const Conv2dLine& l : lines) convs.emplace_back(l.name, l.shape);
      std::vector<std::pair<std::string, LinearShape>> linears;
      for (const auto& row : read_table(shapes_dir + "/predictor_linear.txt", 3))
        linears.emplace_back(row.first, LinearShape{1, row.second[0], row.second[1]});
      if (peak_bf16 > 0) run_bf16_benches(report, re, convs, linears, batches, threads, repeat, cpu_clock, peak_bf16);
      if (peak_int8 > 0) run_int8_benches(report, re, convs, linears, batches, threads, repeat, cpu_clock, peak_int8);
    }

    // ---- the narrow transposed convolution, pools, means, softmax, gate (bench_small.cpp) ----
    run_small_benches(report, re, shapes_dir, isa, threads, repeat, cpu_clock, batches);

    // ---- 16-bit weight widening, per layer (bench_widen.cpp) ----
    run_widen_benches(report, re, isa, threads, repeat, cpu_clock);

    // ---- the conv2d and ConvTranspose2d entries again, through oneDNN (bench_onednn.cpp) ----
    if (with_onednn)
      for (int batch : batches) {
        for (const Conv2dLine& l : lines) {
          Conv2dShape s = l.shape;
          s.n = batch;
          bench_onednn_conv2d(report, re, l.name, s, threads, repeat, cpu_clock, isa);
        }
        for (const auto& row : read_table(shapes_dir + "/decoder_conv_transpose2d.txt", 7)) {
          const std::vector<int>& v = row.second;
          const ConvTranspose2dShape s{batch, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
          // Useful multiply-adds, as the m2d entry counts them.
          const double macs = s.h == 1 && s.w == 1 && s.pad == 0 ? double(batch) * s.c_in * s.c_out * s.k * s.k
                                                                 : deconv_phase_macs(deconv_geom(s));
          bench_onednn_deconv2d(report, re, row.first, s, 2 * macs, threads, repeat, cpu_clock, isa);
        }
      }

    // ---- the graph, on every backend asked for ----
    for (Backend b : backends)
      run_graph_benches(report, re, model_path, isa, threads, repeat, cpu_clock, b, warmup, precision);
    report.finish();
  } catch (const std::regex_error& e) {
    std::fprintf(stderr, "m2d-bench: --filter '%s' is not a regular expression: %s\n", filter.c_str(), e.what());
    return exit_code(Status::bad_argument);
  }
  return 0;
  });
}

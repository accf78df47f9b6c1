// m2d-bench's oneDNN entries (bench/bench_onednn.h). Each entry runs the layer through its own
// run() with a oneDNN session in the context, as the graph does, on a fresh engine of its own
// (the primitive is created by time_ms's warm-up call, outside the timed runs).
#include "bench/bench_onednn.h"

#include <memory>
#include <vector>

#include "nets/layers.h"
#include "nets/onednn_layers.h"

namespace m2d {
namespace {

std::vector<float> filled(size_t count, float value) {
  std::vector<float> v(count);
  for (size_t i = 0; i < count; ++i) v[i] = value + float(i % 97) * 1e-3f;
  return v;
}

// Times run(&ctx) with a oneDNN session of a fresh engine in the context, and reports it.
template <class Run>
void time_through_onednn(BenchReport& report, const std::string& entry, double flops, int threads, int repeat,
                         bool cpu_clock, Isa isa, Run&& run) {
  const std::shared_ptr<onednn::Engine> engine = make_onednn_engine();
  ExecContext ctx;
  ctx.threads = threads;
  ctx.isa = isa;
  OnednnRun session(engine.get(), ctx, nullptr, 0);
  const Timing t = time_ms(repeat, [&] { run(&ctx); }, cpu_clock);
  report.add({entry, t.median, t.best, flops, 0, 1, "onednn", threads, isa});
}

}  // namespace

void bench_onednn_conv2d(BenchReport& report, const std::regex& filter, const std::string& name, const Conv2dShape& s,
                         int threads, int repeat, bool cpu_clock, Isa isa) {
  const std::string entry = "conv2d/" + name + "/bs" + std::to_string(s.n) + "/onednn";
  if (!std::regex_search(entry, filter)) return;
  Conv2dLayer l;
  l.name = name;
  l.shape = s;
  l.weights = filled(size_t(s.c_out) * s.c_in * s.kh * s.kw, -0.05f);
  l.bias = filled(size_t(s.c_out), 0.01f);
  l.act = Activation::relu;
  const std::vector<float> src = filled(size_t(s.n) * s.c_in * s.h * s.w, 0.1f);
  std::vector<float> dst(size_t(s.n) * l.out_floats());
  time_through_onednn(report, entry, double(s.macs()) * 2, threads, repeat, cpu_clock, isa,
                      [&](const ExecContext* ctx) { l.run(s.n, src.data(), nullptr, dst.data(), ctx); });
}

void bench_onednn_deconv2d(BenchReport& report, const std::regex& filter, const std::string& name,
                           const ConvTranspose2dShape& s, double flops, int threads, int repeat, bool cpu_clock, Isa isa) {
  const std::string entry = "conv_transpose2d/" + name + "/bs" + std::to_string(s.n) + "/onednn";
  if (!std::regex_search(entry, filter)) return;
  ConvTranspose2dLayer l;
  l.name = name;
  l.shape = s;
  l.weights = filled(size_t(s.c_in) * s.c_out * s.k * s.k, -0.05f);
  l.bias = filled(size_t(s.c_out), 0.01f);
  l.act = Activation::relu;
  const std::vector<float> src = filled(size_t(s.n) * s.c_in * s.h * s.w, 0.1f);
  std::vector<float> dst(size_t(s.n) * l.out_floats());
  time_through_onednn(report, entry, flops, threads, repeat, cpu_clock, isa,
                      [&](const ExecContext* ctx) { l.run(s.n, src.data(), dst.data(), ctx); });
}

}  // namespace m2d

// m2d-bench: the narrow transposed convolution and the small kernels (bench_small.h). Timed as
// the graph runs them: one `omp parallel num_threads(T)` region per call, each thread its share.
#include "bench/bench_small.h"

#include <omp.h>

#include <fstream>
#include <sstream>

#include "audio/melody_kernels.h"
#include "common/error.h"
#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/gate/gate.h"
#include "kernels/maxpool2d/maxpool2d_fast.h"
#include "kernels/mean/mean_fast.h"
#include "kernels/softmax/softmax.h"
#include "nets/exec.h"

namespace m2d {
namespace {

template <class Body>
Timing time_parallel(int threads, int repeat, bool cpu_clock, Body&& body) {
  return time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
    body(ThreadSplit{omp_get_thread_num(), omp_get_num_threads()});
  }, cpu_clock);
}

}  // namespace

void run_small_benches(BenchReport& report, const std::regex& filter, const std::string& shapes_dir, Isa isa,
                       int threads, int repeat, bool cpu_clock, const std::vector<int>& batches) {
  const std::string tail = std::string("_") + isa_name(isa);
  // ---- D1 layers with c_out < 8 on the direct kernel (the phase entries above time the GEMM) ----
  const std::string path = shapes_dir + "/decoder_conv_transpose2d.txt";
  std::ifstream in(path);
  if (!in) throw Error(Status::io_error, path + ": cannot open (pass --shapes DIR)");
  std::string text;
  while (std::getline(in, text)) {
    if (text.empty() || text[0] == '#') continue;
    std::istringstream f(text);
    std::string layer;
    int v[7];
    if (!(f >> layer >> v[0] >> v[1] >> v[2] >> v[3] >> v[4] >> v[5] >> v[6]))
      throw Error(Status::bad_file, path + ": expected a name and 7 integers in '" + text + "'");
    for (int batch : batches) {
      const ConvTranspose2dShape s{batch, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
      const DeconvGeom d = deconv_geom(s);
      if (!deconv_narrow_applies(d) && !(s.h == 1 && s.w == 1) && batch > 1) {
        // The phase GEMM image by image (experiment: a phase's strided writes stay in L2/L3).
        const std::string pname = "conv_transpose2d/" + layer + "/bs" + std::to_string(batch) + "/deconv_f32_phases_per_image" + tail;
        if (!std::regex_search(pname, filter)) continue;
        BenchBuffer w = bench_buffer(size_t(s.c_in) * s.c_out * s.k * s.k, -0.05f);
        BenchBuffer src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
        BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.out_h() * s.out_w());
        DeconvGeom one = d;
        one.n = 1;
        BenchBuffer packed = bench_buffer(deconv_packed_floats(one));
        deconv_pack(one, w.get(), packed.get());
        const size_t stride = (deconv_scratch_floats(one) + 15) / 16 * 16;
        BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
        const int64_t in_img = int64_t(s.c_in) * s.h * s.w, out_img = int64_t(s.c_out) * s.out_h() * s.out_w();
        const Timing t = time_parallel(threads, repeat, cpu_clock, [&](const ThreadSplit& split) {
          for (int img = 0; img < batch; ++img)
            deconv_f32_phases(isa, one, src.get() + img * in_img, packed.get(), bias.get(), dst.get() + img * out_img,
                              Activation::relu, split, scratch.get() + stride * size_t(split.index));
        });
        report.add({pname, t.median, t.best, 2 * deconv_phase_macs(d), 0, 1, "", threads, isa});
        continue;
      }
      const std::string name = "conv_transpose2d/" + layer + "/bs" + std::to_string(batch) + "/deconv_narrow_f32" + tail;
      if (!deconv_narrow_applies(d) || (s.h == 1 && s.w == 1) || !std::regex_search(name, filter)) continue;
      BenchBuffer w = bench_buffer(size_t(s.c_in) * s.c_out * s.k * s.k, -0.05f);
      BenchBuffer src = bench_buffer(size_t(batch) * s.c_in * s.h * s.w, 0.1f), bias = bench_buffer(size_t(s.c_out), 0.01f);
      BenchBuffer dst = bench_buffer(size_t(batch) * s.c_out * s.out_h() * s.out_w());
      BenchBuffer packed = bench_buffer(deconv_narrow_packed_floats(d));
      deconv_narrow_pack(d, w.get(), packed.get());
      const size_t stride = (deconv_narrow_scratch_floats(d) + 15) / 16 * 16;
      BenchBuffer scratch = bench_buffer(stride * size_t(threads) + 16);
      const Timing t = time_parallel(threads, repeat, cpu_clock, [&](const ThreadSplit& split) {
        deconv_narrow_f32(isa, d, src.get(), packed.get(), bias.get(), dst.get(), Activation::none, split,
                          scratch.get() + stride * size_t(split.index));
      });
      // Useful multiply-adds, as the phase entries count them (cropped border taps excluded).
      report.add({name, t.median, t.best, 2 * deconv_phase_macs(d), 0, 1, "", threads, isa});
    }
  }

  // ---- the melody extractor's spectrum step: one frame's 1025 bins (n_fft 2048), single-threaded ----
  {
    const int n = 1025;
    const std::string name = "melody/power_magnitude/n1025x1000/melody_power_magnitude_sse2";
    const std::string ref = "melody/power_magnitude/n1025x1000/melody_power_magnitude_ref";
    if (std::regex_search(name, filter) || std::regex_search(ref, filter)) {
      BenchBuffer spec = bench_buffer(2 * size_t(n), 0.3f), pw = bench_buffer(size_t(n)), mag = bench_buffer(size_t(n));
      constexpr int kFrames = 1000;  // timed as 1000 frames
      const Timing t = time_ms(repeat, [&] {
        for (int f = 0; f < kFrames; ++f) melody_power_magnitude(spec.get(), n, pw.get(), mag.get());
      }, cpu_clock);
      report.add({name, t.median, t.best, 0, 0, 1, "", 1, isa});
      const Timing r = time_ms(repeat, [&] {
        for (int f = 0; f < kFrames; ++f) melody_power_magnitude_ref(spec.get(), n, pw.get(), mag.get());
      }, cpu_clock);
      report.add({ref, r.median, r.best, 0, 0, 1, "", 1, isa});
    }
  }

  // ---- the paper graph's small layers (E: stem 64 x 128 x 128 -> pool; conv6 512 x 4 x 4; P: 512, K 1101) ----
  for (int batch : batches) {
    const std::string bs = "/bs" + std::to_string(batch) + "/";
    {
      const Maxpool2dShape s{batch, 64, 64, 64, 3, 2, 1};
      const std::string name = "maxpool2d/E.pool" + bs + "maxpool2d_f32_3x3s2" + tail;
      if (std::regex_search(name, filter)) {
        BenchBuffer src = bench_buffer(size_t(batch) * s.c * s.h * s.w, 0.1f);
        BenchBuffer dst = bench_buffer(size_t(batch) * s.c * s.out_h() * s.out_w());
        const Timing t = time_parallel(threads, repeat, cpu_clock,
                                       [&](const ThreadSplit& sp) { maxpool2d_f32(isa, s, {src.get(), dst.get()}, sp); });
        report.add({name, t.median, t.best, 0, 0, 1, "", threads, isa});
        const std::string ref = "maxpool2d/E.pool" + bs + "maxpool2d_f32_nchw_ref";
        const Timing r = time_parallel(threads, repeat, cpu_clock, [&](const ThreadSplit& sp) {
          maxpool2d_f32_planes_ref(s, {src.get(), dst.get()}, sp);
        });
        report.add({ref, r.median, r.best, 0, 0, 1, "", threads, isa});
      }
    }
    const struct { const char* name; int64_t rows, len; } means[] = {{"E.width_mean", 512 * 4, 4}, {"E.step_mean", 512, 4}};
    for (const auto& m : means) {
      const std::string name = std::string("mean/") + m.name + bs + "mean_f32_lastaxis" + tail;
      if (!std::regex_search(name, filter)) continue;
      const MeanShape s{m.rows * batch, m.len};
      BenchBuffer src = bench_buffer(size_t(s.rows * s.len), 0.1f), dst = bench_buffer(size_t(s.rows));
      const Timing t = time_parallel(threads, repeat, cpu_clock,
                                     [&](const ThreadSplit& sp) { mean_f32_lastaxis(isa, s, {src.get(), dst.get()}, sp); });
      report.add({name, t.median, t.best, double(s.rows * s.len), 0, 1, "", threads, isa});
    }
    {
      const std::string name = "softmax/P.probs" + bs + "softmax_f32" + tail;
      if (std::regex_search(name, filter)) {
        const int64_t cols = 1101;
        BenchBuffer src = bench_buffer(size_t(batch * cols), -1.f), dst = bench_buffer(size_t(batch * cols));
        const Timing t = time_parallel(threads, repeat, cpu_clock, [&](const ThreadSplit& sp) {
          softmax_f32(isa, batch, cols, src.get(), dst.get(), sp);
        });
        report.add({name, t.median, t.best, 0, 0, 1, "", threads, isa});
        const Timing r = time_ms(repeat, [&] { softmax_f32_rows_ref(batch, cols, src.get(), dst.get(), ThreadSplit{}); }, cpu_clock);
        report.add({"softmax/P.probs" + bs + "softmax_f32_ref", r.median, r.best, 0, 0, 1, "", 1, isa});
      }
    }
    {
      const std::string name = "gate/P.gate" + bs + "gate_f32" + tail;
      if (std::regex_search(name, filter)) {
        const int64_t count = 512 * int64_t(batch);
        BenchBuffer x = bench_buffer(size_t(count), 0.1f), h = bench_buffer(size_t(count), 0.2f),
                    g = bench_buffer(size_t(count), 0.5f);
        // One thread, as P runs it outside a team region (a parallel region costs more than 512 x
        // batch multiply-adds); inside one (Model::run_chunk) it splits like the other layers.
        const Timing t = time_ms(repeat, [&] { gate_f32(isa, count, x.get(), h.get(), g.get(), x.get()); }, cpu_clock);
        report.add({name, t.median, t.best, 2.0 * double(count), 0, 1, "", 1, isa});
      }
    }
  }
  // The barrier between the layers of a team region (nets/team_barrier.h) against OpenMP's, as
  // exec_team would cross them: 1000 crossings per timed run, one region.
  if (threads > 1) {
    constexpr int kCrossings = 1000;
    const std::string team_name = "barrier/team/x1000", omp_name = "barrier/omp/x1000";
    if (std::regex_search(team_name, filter)) {
      const Timing t = time_ms(repeat, [&] {
        TeamBarrier barrier;
#pragma omp parallel num_threads(threads)
        {
          team_barrier_setup(barrier);  // as exec_team sets it up
          for (int i = 0; i < kCrossings; ++i) barrier.wait();
        }
      }, cpu_clock);
      report.add({team_name, t.median, t.best, 0, 0, 1, "", threads, isa});
    }
    if (std::regex_search(omp_name, filter)) {
      const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        for (int i = 0; i < kCrossings; ++i) {
#pragma omp barrier
        }
      }, cpu_clock);
      report.add({omp_name, t.median, t.best, 0, 0, 1, "", threads, isa});
    }
  }
}

}  // namespace m2d

#include "bench/bench_widen.h"

#include <omp.h>

#include <random>
#include <string>
#include <vector>

#include "kernels/eltwise/widen.h"
#include "kernels/thread_split.h"

namespace m2d {

void run_widen_benches(BenchReport& report, const std::regex& filter, Isa isa, int threads, int repeat,
                       bool cpu_clock) {
  struct Layer {
    const char* name;
    WidenShape shape;
    bool bn;
  };
  // E's largest convolution (stage 4 conv2: 512 x 4608, 8-channel panels, BN folded at widening),
  // its 2 MiB chunk as m2d-infer runs it, and P's largest linear (fc1: 1024 x 512, 32-wide panels).
  const Layer layers[] = {
      {"E.s4.conv2", {64, 4608, 8, HalfType::f16}, true},
      {"E.s4.conv2.chunk", {14, 4608, 8, HalfType::f16}, true},
      {"P.fc1", {32, 512, 32, HalfType::f16}, true},
      {"P.input", {16, 512, 32, HalfType::f16}, false},
  };
  for (const Layer& l : layers)
    for (HalfType type : {HalfType::f16, HalfType::bf16}) {
      WidenShape s = l.shape;
      s.type = type;
      const std::string name = std::string("widen/") + l.name + (type == HalfType::f16 ? "/f16" : "/bf16") +
                               (l.bn ? "/bn" : "") + "/widen_panels_" + isa_name(isa);
      if (!std::regex_search(name, filter)) continue;
      std::mt19937 rng(1);
      std::vector<uint16_t> src(size_t(s.floats()));
      // Finite values of either type: random exponents near 1, random mantissas.
      for (uint16_t& v : src) v = uint16_t(type == HalfType::f16 ? 0x3000 + rng() % 0x1000 : 0x3e00 + rng() % 0x100);
      std::vector<double> scale(size_t(s.blocks * s.width), 0.75);
      BenchBuffer dst = bench_buffer(size_t(s.floats()));
      const double* sc = l.bn ? scale.data() : nullptr;
      const Timing t = time_ms(repeat, [&] {
#pragma omp parallel num_threads(threads)
        {
          const IndexRange r = split_range(s.blocks, ThreadSplit{omp_get_thread_num(), omp_get_num_threads()});
          widen_panels(isa, s, src.data(), sc, dst.get(), r.begin, r.end);
        }
      }, cpu_clock);
      report.add({name, t.median, t.best, double(s.floats()), 0, 1, "", threads, isa});
    }
}

}  // namespace m2d

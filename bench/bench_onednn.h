// m2d-bench's oneDNN entries (--backend ...,onednn; builds with -DM2D_WITH_ONEDNN=ON): the same
// layer as the m2d entry next to it, through oneDNN, named <family>/<layer>/bs<n>/onednn.
#pragma once

#include <regex>
#include <string>

#include "bench/bench_util.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"

namespace m2d {

// conv2d/<name>/bs<n>/onednn: bias + ReLU epilogue, like BenchConv2d.
void bench_onednn_conv2d(BenchReport& report, const std::regex& filter, const std::string& name, const Conv2dShape& s,
                         int threads, int repeat, bool cpu_clock, Isa isa);
// conv_transpose2d/<name>/bs<n>/onednn: bias + ReLU; flops = useful multiply-adds (as m2d's entry).
void bench_onednn_deconv2d(BenchReport& report, const std::regex& filter, const std::string& name,
                           const ConvTranspose2dShape& s, double flops, int threads, int repeat, bool cpu_clock, Isa isa);

}  // namespace m2d

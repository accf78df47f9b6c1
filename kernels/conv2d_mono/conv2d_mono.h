// Convolution of a single input channel: the encoder's stem (1 -> 64 channels, 7x7, stride 2,
// pad 3, on the 128x128 mel patch). On the implicit-GEMM engine its K is only 49: every 32-pixel
// panel packs 49 stride-2 gathers for a 49-step k loop, and the packing, the panel walk and the
// epilogue were a third of the layer (perf), which ran at 33-48% of the FMA peak.
// Here each output row's kh input rows are split once into their stride phases (phase ph holds
// input columns s*j + ph at j, zero-padded), so that every tap reads its 32 output pixels as two
// plain loads at a fixed offset; the 8x32 tile's k loop runs over the taps straight from those
// rows, and its epilogue stores to dst. The work is split by output rows, claimed where t.claims
// is set (kernels/work_claims.h; any batch, any split: each element is computed alike, so
// results do not depend on either).
// Weights: the GEMM engine's [ceil(c_out/8)][kh*kw][8] (gemm_pack_oihw with K = kh*kw).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "kernels/conv2d/conv2d.h"
#include "kernels/cpu_features.h"
#include "kernels/maxpool2d/maxpool2d.h"
#include "kernels/thread_split.h"

namespace m2d {

// One input channel, stride 1 or 2, at most 64 taps (the tap table lives on the stack).
bool conv2d_mono_applies(const Conv2dShape& s, std::string* why_not);

// Where the phase rows of one output row lie in a thread's scratch.
struct MonoGeom {
  int stride;  // = phases per row
  int left;    // phase columns before input column 0's (the padding on the left)
  int used;    // phase columns the taps of the output row read
  int width;   // phase columns per row in scratch (used, padded for the 32-lane tiles, multiple of 16)
};
MonoGeom conv2d_mono_geom(const Conv2dShape& s);
// Scratch offset of tap (ky, kx) for output column 0: the tap reads output column ox at + ox.
int64_t conv2d_mono_tap_offset(const Conv2dShape& s, const MonoGeom& m, int ky, int kx);
size_t conv2d_mono_scratch_floats(const Conv2dShape& s);  // per thread

// The plain twin (same phase rows, taps in the same order) the AVX-512 engine is tested against.
void conv2d_f32_mono_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#if M2D_HAS_AVX512
void conv2d_f32_mono_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#endif

// The stem and the max-pool after it (3x3, stride 2, pad 1: E's) in one pass, dst = the pooled
// [n][c_out][out_h / 2][out_w / 2]. Per pooled row, the (up to three) convolution rows it needs
// are computed (each once per thread share, one more at a share's start), each tile pooled
// horizontally in registers as it leaves the k loop, into a ring of three such half-width rows
// in scratch, and the pooled row is their maximum top to bottom: the convolution's output (1 MiB
// per image on E) is never written and the pool needs no pass of its own. Bit-equal to
// conv2d_f32_mono_avx512 then maxpool2d_f32_3x3s2_avx512, NaNs included (the same maxima in the
// same order: kernels/maxpool2d/maxpool_row_avx512.h). Takes no residual; even out_h and out_w a
// multiple of 32.
bool conv2d_mono_maxpool_applies(const Conv2dShape& s, const Maxpool2dShape& p, std::string* why_not);
size_t conv2d_mono_maxpool_scratch_floats(const Conv2dShape& s);  // per thread
#if M2D_HAS_AVX512
void conv2d_f32_mono_maxpool_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#endif

}  // namespace m2d

// Direct transposed convolution for very few output channels (c_out < 8; D1's last layer is
// 64 -> 1): the phase GEMM (conv_transpose2d_pack.h) would fill 1 of its 8 tile rows and spend
// its time on im2col. Here every output row (img, oy) is one work unit: for each x-phase
// b = ox mod sx, 16-lane vectors run along the phase's outputs q (ox = q * sx + b), each
// c_out accumulates all c_in x taps in registers (two chains over even / odd c_in), the taps'
// inputs are unaligned masked loads of src rows (zero outside the image), and the phases are
// interleaved into dst (two-vector permutes for sx = 2) with bias and activation. The input rows
// a row needs are first copied, all c_in of them, into a per-thread ring of row slots
// ([slot][c_in][w + 16]): src's channel planes are 16 KiB apart in D1.7, so its c_in rows would
// share a handful of cache sets and evict each other before the next output row reuses them.
// Any k, stride, pad per axis (DeconvGeom); per output the sum order is fixed (c_in parity
// chains, then taps ky, kx ascending), so results do not depend on the thread split or batch.
// Weights: PyTorch's [c_in][c_out][ky][kx] in; packed [ky][kx][c_in][c_out].
#pragma once

#include <cstddef>

#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"

namespace m2d {

constexpr int kDeconvNarrowMaxCout = 7;

// True when the direct kernel takes d (c_out <= kDeconvNarrowMaxCout, x stride <= 16, at most 16 taps per axis
// phase); d must be valid (deconv_validate).
bool deconv_narrow_applies(const DeconvGeom& d);
size_t deconv_narrow_packed_floats(const DeconvGeom& d);
void deconv_narrow_pack(const DeconvGeom& d, const float* w, float* packed);
size_t deconv_narrow_scratch_floats(const DeconvGeom& d);  // per thread (row buffer + ring), 64-byte aligned by the caller

// The ring of input rows: slots (> the most y taps of a row) x c_in rows of row_stride floats.
int deconv_narrow_row_slots(const DeconvGeom& d);
int deconv_narrow_row_stride(const DeconvGeom& d);
// Copies input row iy of image img (all c_in) into its slot unless tags say it is there.
// tags: row_slots ints, -1 initially; ring: the slots. Returns the slot's first row.
const float* deconv_narrow_load_row(const DeconvGeom& d, const float* src, int img, int iy, float* ring, int64_t* tags);

// One tap of an output row: input row / column offset and the kernel index.
struct DeconvNarrowTap {
  int k;    // ky or kx
  int off;  // iy, or d with ix = q + d
};
// The y taps of output row oy (iy inside [0, h)), ky ascending; returns how many (<= 16).
int deconv_narrow_ytaps(const DeconvGeom& d, int oy, DeconvNarrowTap* taps);
// The x taps of x-phase b, kx ascending; returns how many (<= 16).
int deconv_narrow_xtaps(const DeconvGeom& d, int b, DeconvNarrowTap* taps);
int deconv_narrow_phase_outs(const DeconvGeom& d, int b);  // outputs q of x-phase b

// dst = act(convT(src) + bias). Thread t takes a contiguous share of the n * out_h rows.
void deconv_narrow_f32_avx512(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                              float* dst, Activation act, const ThreadSplit& t, float* scratch);
void deconv_narrow_f32_avx2(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                            float* dst, Activation act, const ThreadSplit& t, float* scratch);
void deconv_narrow_f32_scalar(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                              float* dst, Activation act, const ThreadSplit& t, float* scratch);
// The engine for isa (which must be cpu_supports()).
void deconv_narrow_f32(Isa isa, const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                       float* dst, Activation act, const ThreadSplit& t, float* scratch);

}  // namespace m2d

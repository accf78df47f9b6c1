// Fast ConvTranspose2d/1d: each transposed convolution is stride_y x stride_x ordinary
// convolutions ("phases"), one per output residue (a, b) = (oy mod s, ox mod s), run on the
// implicit-GEMM engine (conv2d_pack.h). For the stride-2 4x4 layers of D1 a phase is a 2x2 conv
// over the input, so no multiply is spent on the zeros a zero-insertion scheme would add; k3 s1
// is the single phase with the kernel flipped. A phase writes every s-th output row and column
// (GemmConvGeom's y_step/x_step), the phases cover dst exactly once, so they need no barrier.
// Weights: PyTorch's [c_in][c_out][ky][kx] in, one gemm8 block per phase out, back to back.
#pragma once

#include <cstddef>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv_transpose1d/conv_transpose1d.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"

namespace m2d {

// A transposed convolution with per-axis kernel, stride and padding (ConvTranspose1d is h = 1).
struct DeconvGeom {
  int n, c_in, h, w, c_out, ky, kx, sy, sx, py, px;
  int out_h() const { return (h - 1) * sy - 2 * py + ky; }
  int out_w() const { return (w - 1) * sx - 2 * px + kx; }
};
DeconvGeom deconv_geom(const ConvTranspose2dShape& s);
DeconvGeom deconv_geom(const ConvTranspose1dShape& s);
// Throws Error(bad_argument) naming `what` when the geometry is empty or padding >= kernel.
void deconv_validate(const DeconvGeom& d, const char* what);

int deconv_phase_count(const DeconvGeom& d);  // sy * sx
GemmConvGeom deconv_phase_geom(const DeconvGeom& d, int phase);
size_t deconv_packed_floats(const DeconvGeom& d);  // all phases
// Multiply-adds of all phases: the useful ones (a stride-2 4x4 layer's cropped border taps are
// not counted), what m2d-bench rates every engine of a transposed convolution by.
double deconv_phase_macs(const DeconvGeom& d);
// w: [c_in][c_out][ky][kx]; packed: deconv_packed_floats(d) floats.
void deconv_pack(const DeconvGeom& d, const float* w, float* packed);
size_t deconv_scratch_floats(const DeconvGeom& d);  // per thread
// deconv_f32_phases runs all phases band by band, a band of output rows about this big.
constexpr int64_t kDeconvBandBytes = int64_t(512) << 10;

// Every phase on the engine for isa; a.weights = deconv_pack's output.
void deconv_f32_phases(Isa isa, const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                       float* dst, Activation act, const ThreadSplit& t, float* scratch);

}  // namespace m2d

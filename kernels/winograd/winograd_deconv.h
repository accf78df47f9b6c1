// Winograd for D1's stride-2 4x4 transposed convolutions (k4, stride 2, pad 1): F(3x3, 2x2) on
// each of the four phases, all four from one shared 4x4 input patch.
//
// Per axis, output 2m reads x[m-1], x[m] (taps 3, 1) and output 2m+1 reads x[m], x[m+1] (taps 2,
// 0): each phase is a 2-tap correlation. On the patch d = x[3t-1 .. 3t+2] F(3, 2) gives phase 0 at
// m = 3t .. 3t+2 and phase 1 at m = 3t-1 .. 3t+1, so one patch yields the six consecutive outputs
// 6t-1 .. 6t+4, and a 4x4 patch a 6x6 output block. The points are F(2x2, 3x3)'s (0, 1, -1, inf),
// so V = B^T d B is winograd.h's input transform exactly, and per phase
//   U = G g G^T     G   = [1 0; 1/2 1/2; 1/2 -1/2; 0 -1]      g: the phase's 2x2 taps
//   Y = A^T M A     A^T = [1 1 1 0; 0 1 -1 0; 0 1 1 1]        3x3 outputs of the phase
// 16 multiplies per 9 outputs and (input, output channel) pair against 36 for the phase GEMMs'
// 4 taps: 2.25x fewer, less what the ragged grid wastes. The grid's first row and column of
// blocks start at output -1 (cropped), so a plane of 2h rows takes ceil((2h + 1) / 6) tile rows:
// 18 for 16 (D1.3 at 16x16 input: 1.78x fewer multiply-adds net), 66 for 64 (D1.5: 2.12x).
//
// Columns are tiles over the whole batch, (img, ty, tx), in 32-tile panels as in winograd.h, so
// results do not depend on the batch or the thread split. The GEMM's rows are (output channel,
// phase): a block of 8 rows is 2 output channels x 4 phases, so one block's output transform
// writes whole 6x6 blocks of 2 channels, rows of contiguous pixels.
// Weights: [c_out / 2][16][c_in][8] (row block, xi, input channel, 4 * (oc % 2) + phase), phase
// = 2 * (output row parity) + output column parity.
#pragma once

#include <cstddef>
#include <string>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"
#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"

namespace m2d {

// k4 s2 p1, an even c_out, an input plane of at least 8x8 (on 4x4 the 12x12 grid for an 8x8
// output wastes what the transform saves) and at most 256 input channels (V of a panel, [16]
// [c_in][32], then fits 512 KiB of L2).
bool winograd_deconv_applies(const ConvTranspose2dShape& s, std::string* why_not);

// The tile grid as a GemmConvGeom (out_h / out_w = tile rows / columns, c_out = 4 * c_out GEMM
// rows, k() = c_in), for gemm_work and gemm_panel_segments.
GemmConvGeom winograd_deconv_tile_geom(const ConvTranspose2dShape& s);

size_t winograd_deconv_packed_floats(int c_in, int c_out);
// From PyTorch's ConvTranspose2d weights [c_in][c_out][4][4]; the transform runs in double and
// rounds once.
void winograd_deconv_pack(int c_in, int c_out, const float* iohw, float* packed);
size_t winograd_deconv_scratch_floats(const ConvTranspose2dShape& s);  // per thread (any split)

// a.weights = winograd_deconv_pack's output. The scalar engine is the plain twin the AVX-512 one
// is tested against, and what a run capped below AVX-512 would use.
void conv_transpose2d_f32_winograd_scalar(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                          const ThreadSplit& t, float* scratch);
#if M2D_HAS_AVX512
void conv_transpose2d_f32_winograd_avx512(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                          const ThreadSplit& t, float* scratch);
#endif
void conv_transpose2d_f32_winograd(Isa isa, const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                   const ThreadSplit& t, float* scratch);

}  // namespace m2d

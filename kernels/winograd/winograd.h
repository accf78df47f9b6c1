// Winograd F(2x2, 3x3) for the 3x3 stride-1 pad-1 convolutions (E's bottleneck conv2 on 8x8 and
// larger planes, D1's k3 s1 transposed convolutions): each 2x2 output tile is computed from its
// 4x4 input patch with 16 multiplies per (input, output channel) pair instead of 36, so these
// layers do 2.25x fewer multiply-adds than the implicit GEMM (kernels/conv2d/conv2d_pack.h).
//   U = G g G^T     (weights, once at load)       G   = [1 0 0; 1/2 1/2 1/2; 1/2 -1/2 1/2; 0 0 1]
//   V = B^T d B     (each input patch, per panel) B^T = [1 0 -1 0; 0 1 1 0; 0 -1 1 0; 0 1 0 -1]
//   M_xi = sum_ic U_xi[oc][ic] V_xi[ic][tile]     (16 GEMMs with K = c_in, xi = 4 i + j)
//   Y = A^T M A     (2x2 outputs, then bias, residual, activation)  A^T = [1 1 1 0; 0 1 -1 -1]
// Columns are tiles over the whole batch, (img, ty, tx), in 32-tile panels like the GEMM engine's
// pixels, so results do not depend on the batch or the thread split. The transforms add a few
// roundings: against the direct convolution the error stays below 1e-5 of the output's scale
// (tests/kernels/test_conv2d.cpp).
// Weights: [ceil(c_out/8)][16][c_in][8] (row block, xi, input channel, 8 output channels).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "kernels/conv2d/conv2d.h"
#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"

namespace m2d {

// 3x3, stride 1, pad 1, even output planes of at least 8x8 (4x4 planes give 4 tiles per image:
// too few to fill a panel, the GEMM engine keeps them).
bool winograd_applies(const Conv2dShape& s, std::string* why_not);

size_t winograd_packed_floats(int c_out, int c_in);
// From OIHW [c_out][c_in][3][3]; the transform runs in double and rounds once.
void winograd_pack_oihw(int c_out, int c_in, const float* oihw, float* packed);
// From ConvTranspose2d weights [c_in][c_out][3][3]: a k3 stride-1 pad-1 transposed convolution
// is the 3x3 pad-1 convolution with the kernel flipped and the channel axes swapped (D1's k3
// layers run on this engine as Conv2dShape{n, c_in, h, w, c_out, 3, 3, 1, 1}).
void winograd_pack_transposed(int c_in, int c_out, const float* iohw, float* packed);
size_t winograd_scratch_floats(const Conv2dShape& s);  // per thread (any split)

// The engines (Conv2dArgs::weights = winograd_pack_oihw's output). The scalar one is the plain
// twin the AVX-512 one is tested against, and what a run capped below AVX-512 uses.
void conv2d_f32_winograd_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#if M2D_HAS_AVX512
void conv2d_f32_winograd_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#endif
// The AVX-512 engine when isa is avx512 (and this build has it), the scalar one otherwise.
void conv2d_f32_winograd(Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);

// ---- F(4x4, 3x3) ----
// The same scheme on 4x4 output tiles from 6x6 input patches: 36 multiplies per 16 outputs and
// (input, output channel) pair, 4x fewer than direct and 1.78x fewer than F(2x2, 3x3), for a
// larger transform error. The points 0, 1, -1, 1/2, -2 (not the usual +-2) halve it in fp32
// (Barabasz et al., "Error analysis and improving the accuracy of Winograd convolution"; a
// simulation here: 2-4e-6 against 4-9e-6 of the output's scale for 16-128 input channels), and
// every entry of B and A is exact in binary.
//   G   = [1 0 0; 1/3 1/3 1/3; -1/3 1/3 -1/3; -16/15 -8/15 -4/15; 1/15 -2/15 4/15; 0 0 1]
//   B^T = [1 -3/2 -2 3/2 1 0; 0 -1 1/2 5/2 1 0; 0 1 -5/2 1/2 1 0; 0 -2 -1 2 1 0;
//          0 1/2 -1 -1/2 1 0; 0 1 -3/2 -2 3/2 1]
//   A^T = [1 1 1 1 1 0; 0 1 -1 1/2 -2 0; 0 1 1 1/4 4 0; 0 1 -1 1/8 -8 1]
// Weights: [ceil(c_out/8)][36][c_in][8]. It takes planes in multiples of 4 of at least 16x16 (a
// panel of 32 tiles is two 16x16 images, or half of a 32x32 one) with at most 128 input
// channels: V of a panel, [36][c_in][32], then stays within 590 KiB of L2.
bool winograd43_applies(const Conv2dShape& s, std::string* why_not);
size_t winograd43_packed_floats(int c_out, int c_in);
void winograd43_pack_oihw(int c_out, int c_in, const float* oihw, float* packed);
void winograd43_pack_transposed(int c_in, int c_out, const float* iohw, float* packed);
size_t winograd43_scratch_floats(const Conv2dShape& s);  // per thread (any split)
void conv2d_f32_winograd43_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#if M2D_HAS_AVX512
void conv2d_f32_winograd43_avx512(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);
#endif
void conv2d_f32_winograd43(Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch);

// Which of the two a layer of shape s runs (F(4x4) where it applies, then F(2x2)), and its
// packing, scratch and engine: what the layers of nets/ call, so the choice is made once.
enum class WinogradTile { none, f2x2, f4x4 };
WinogradTile winograd_tile_for(const Conv2dShape& s);
size_t winograd_packed_floats(WinogradTile tile, int c_out, int c_in);
void winograd_pack_oihw(WinogradTile tile, int c_out, int c_in, const float* oihw, float* packed);
void winograd_pack_transposed(WinogradTile tile, int c_in, int c_out, const float* iohw, float* packed);
size_t winograd_scratch_floats(WinogradTile tile, const Conv2dShape& s);
void conv2d_f32_winograd(WinogradTile tile, Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t,
                         float* scratch);

}  // namespace m2d

// The F(2x2, 3x3) tile transforms in scalar form (winograd.h has the matrices), and what the
// engines of kernels/winograd/ share. The AVX-512 engine does the same adds in the same order on
// 16 tiles at a time.
#pragma once

#include "kernels/conv2d/conv2d_pack.h"

namespace m2d {

constexpr int kWinogradXi = 16;  // transformed positions per tile (4x4)

// Floats between V's 16 matrices [c_in][32] in the AVX-512 engine's scratch: padded by one cache
// line so that they (and the input planes, also 4 KiB multiples) do not all alias in the 4 KiB
// address bits the load/store disambiguation compares.
inline int64_t winograd_v_stride(int c_in) { return int64_t(c_in) * kGemmNr + 16; }

// The grid of 2x2 output tiles as a GemmConvGeom (out_h/out_w = tiles per column/row), so that
// gemm_share and gemm_panel_segments split and walk it.
GemmConvGeom winograd_tile_geom(const Conv2dShape& s);

// V = B^T d B, v[4 i + j].
inline void winograd_input_tile(const float d[4][4], float v[16]) {
  float t[4][4];  // rows of d combined: t = d B
  for (int r = 0; r < 4; ++r) {
    t[r][0] = d[r][0] - d[r][2];
    t[r][1] = d[r][1] + d[r][2];
    t[r][2] = d[r][2] - d[r][1];
    t[r][3] = d[r][1] - d[r][3];
  }
  for (int j = 0; j < 4; ++j) {
    v[0 + j] = t[0][j] - t[2][j];
    v[4 + j] = t[1][j] + t[2][j];
    v[8 + j] = t[2][j] - t[1][j];
    v[12 + j] = t[1][j] - t[3][j];
  }
}

// Y = A^T M A, m[4 i + j].
inline void winograd_output_tile(const float m[16], float y[2][2]) {
  float s0[4], s1[4];  // A^T M
  for (int j = 0; j < 4; ++j) {
    s0[j] = m[0 + j] + m[4 + j] + m[8 + j];
    s1[j] = m[4 + j] - m[8 + j] - m[12 + j];
  }
  y[0][0] = s0[0] + s0[1] + s0[2];
  y[0][1] = s0[1] - s0[2] - s0[3];
  y[1][0] = s1[0] + s1[1] + s1[2];
  y[1][1] = s1[1] - s1[2] - s1[3];
}

}  // namespace m2d

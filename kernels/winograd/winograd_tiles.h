// The F(2x2, 3x3), F(4x4, 3x3) and F(3x3, 2x2) tile transforms in scalar form (winograd.h and
// winograd_deconv.h have the matrices), and what the engines of kernels/winograd/ share. The
// AVX-512 engine does the same adds in the same order on 16 tiles at a time.
#pragma once

#include "kernels/conv2d/conv2d_pack.h"

namespace m2d {

constexpr int kWinogradXi = 16;  // transformed positions per tile (4x4)

// Floats between V's 16 matrices [c_in][32] in the AVX-512 engine's scratch: padded by one cache
// line so that they (and the input planes, also 4 KiB multiples) do not all alias in the 4 KiB
// address bits the load/store disambiguation compares.
inline int64_t winograd_v_stride(int c_in) { return int64_t(c_in) * kGemmNr + 16; }

// The grid of tile x tile output tiles (2 or 4) as a GemmConvGeom (out_h/out_w = tiles per column/row), so that
// gemm_share and gemm_panel_segments split and walk it.
GemmConvGeom winograd_tile_geom(const Conv2dShape& s, int tile = 2);

// The scalar engines' GEMM for one row r of row block b: m[xi] = sum over ic of U[b][xi][ic][r] *
// v[xi][ic] (weights packed [blocks][xis][c_in][8], v one tile's [xis][c_in]).
inline void winograd_row_dots(const float* weights, int64_t b, int r, int xis, int c_in, const float* v, float* m) {
  for (int xi = 0; xi < xis; ++xi) {
    const float* u = weights + (b * xis + xi) * c_in * kGemmMr + r;
    float acc = 0.f;
    for (int ic = 0; ic < c_in; ++ic) acc += u[int64_t(ic) * kGemmMr] * v[int64_t(xi) * c_in + ic];
    m[xi] = acc;
  }
}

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

// ---- F(3x3, 2x2) of the stride-2 transposed convolutions (winograd_deconv.h) ----
// The input transform is winograd_input_tile's; the output one: Y = A^T M A with
// A^T = [1 1 1 0; 0 1 -1 0; 0 1 1 1], m[4 i + j].
inline void winograd32_at(const float x[4], float y[3]) {
  y[0] = (x[0] + x[1]) + x[2];
  y[1] = x[1] - x[2];
  y[2] = (x[1] + x[2]) + x[3];
}

inline void winograd32_output_tile(const float m[16], float y[3][3]) {
  float s[3][4];  // A^T M, column by column
  for (int j = 0; j < 4; ++j) {
    const float col[4] = {m[j], m[4 + j], m[8 + j], m[12 + j]};
    float sj[3];
    winograd32_at(col, sj);
    for (int i = 0; i < 3; ++i) s[i][j] = sj[i];
  }
  for (int i = 0; i < 3; ++i) winograd32_at(s[i], y[i]);
}

// ---- F(4x4, 3x3) (winograd.h: winograd43_*) ----

constexpr int kWinograd43Xi = 36;  // transformed positions per tile (6x6)

// The rows of B^T (points 0, 1, -1, 1/2, -2) on one 6-vector, grouped as the AVX-512 engine
// groups them (there with fused multiply-adds): t = B^T x.
inline void winograd43_bt(const float x[6], float t[6]) {
  const float d31 = x[3] - x[1], e42 = x[4] - x[2];
  t[0] = ((x[0] + x[4]) + -2.f * x[2]) + 1.5f * d31;
  t[1] = ((x[4] - x[1]) + 0.5f * x[2]) + 2.5f * x[3];
  t[2] = ((x[4] + x[1]) + -2.5f * x[2]) + 0.5f * x[3];
  t[3] = e42 + 2.f * d31;
  t[4] = e42 + -0.5f * d31;
  t[5] = ((x[1] + x[5]) + -2.f * x[3]) + 1.5f * e42;
}

// The rows of A^T on one 6-vector: y = A^T x.
inline void winograd43_at(const float x[6], float y[4]) {
  const float p12 = x[1] + x[2], m12 = x[1] - x[2];
  y[0] = ((x[0] + p12) + x[3]) + x[4];
  y[1] = (m12 + 0.5f * x[3]) + -2.f * x[4];
  y[2] = (p12 + 0.25f * x[3]) + 4.f * x[4];
  y[3] = ((m12 + x[5]) + 0.125f * x[3]) + -8.f * x[4];
}

// V = B^T d B, v[6 i + j].
inline void winograd43_input_tile(const float d[6][6], float v[36]) {
  float t[6][6];  // t[r] = B^T applied along row r of d (= (d B)[r])
  for (int r = 0; r < 6; ++r) winograd43_bt(d[r], t[r]);
  for (int j = 0; j < 6; ++j) {
    const float col[6] = {t[0][j], t[1][j], t[2][j], t[3][j], t[4][j], t[5][j]};
    float vj[6];
    winograd43_bt(col, vj);
    for (int i = 0; i < 6; ++i) v[6 * i + j] = vj[i];
  }
}

// Y = A^T M A, m[6 i + j].
inline void winograd43_output_tile(const float m[36], float y[4][4]) {
  float s[4][6];  // A^T M, column by column
  for (int j = 0; j < 6; ++j) {
    const float col[6] = {m[j], m[6 + j], m[12 + j], m[18 + j], m[24 + j], m[30 + j]};
    float sj[4];
    winograd43_at(col, sj);
    for (int i = 0; i < 4; ++i) s[i][j] = sj[i];
  }
  for (int i = 0; i < 4; ++i) winograd43_at(s[i], y[i]);
}

}  // namespace m2d

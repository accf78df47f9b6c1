// ISA-neutral half of the Winograd engine for D1's stride-2 4x4 transposed convolutions
// (winograd_deconv.h): which shapes it takes, the tile grid, the weight transform, the scratch
// size, the scalar engine and the dispatch.
#include "kernels/winograd/winograd_deconv.h"

#include <algorithm>
#include <cmath>

#include "kernels/winograd/winograd.h"
#include "kernels/winograd/winograd_tiles.h"

namespace m2d {

bool winograd_deconv_applies(const ConvTranspose2dShape& s, std::string* why_not) {
  const char* no = nullptr;
  if (s.k != 4 || s.stride != 2 || s.pad != 1) no = "not a 4x4 stride-2 pad-1 transposed convolution";
  else if (s.c_out % 2 != 0) no = "odd c_out (a row block is 2 output channels x 4 phases)";
  else if (s.h < 8 || s.w < 8) no = "input plane under 8x8 (the 6x6 block grid wastes what it saves)";
  else if (s.c_in > 256) no = "more than 256 input channels (V of a panel would leave L2)";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

GemmConvGeom winograd_deconv_tile_geom(const ConvTranspose2dShape& s) {
  GemmConvGeom g;
  g.n = s.n;
  g.c_in = s.c_in;
  g.h = s.h;
  g.w = s.w;
  g.c_out = 4 * s.c_out;  // GEMM rows: (output channel, phase)
  g.kh = g.kw = 1;        // K of each of the 16 GEMMs is c_in
  g.stride = 1;
  g.pad_y = g.pad_x = 1;
  g.out_h = (2 * s.h + 1 + 5) / 6;  // block rows 6 ty - 1 .. 6 ty + 4 cover 0 .. 2 h - 1
  g.out_w = (2 * s.w + 1 + 5) / 6;
  return g;
}

size_t winograd_deconv_packed_floats(int c_in, int c_out) {
  return size_t((c_out + 1) / 2) * kWinogradXi * size_t(c_in) * kGemmMr;
}

void winograd_deconv_pack(int c_in, int c_out, const float* iohw, float* packed) {
  static constexpr double G[4][2] = {{1, 0}, {0.5, 0.5}, {0.5, -0.5}, {0, -1}};
  std::fill(packed, packed + winograd_deconv_packed_floats(c_in, c_out), 0.f);
  for (int ic = 0; ic < c_in; ++ic)
    for (int oc = 0; oc < c_out; ++oc) {
      const float* w = iohw + (int64_t(ic) * c_out + oc) * 16;
      for (int py = 0; py < 2; ++py)
        for (int px = 0; px < 2; ++px) {
          // The phase's taps: along an axis of parity p, tap u of the correlation is kernel index 3 - p - 2 u.
          double g[2][2];
          for (int u = 0; u < 2; ++u)
            for (int v = 0; v < 2; ++v) g[u][v] = w[(3 - py - 2 * u) * 4 + (3 - px - 2 * v)];
          const int row = 4 * (oc % 2) + 2 * py + px;
          for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
              double u = 0;  // (G g G^T)[i][j]
              for (int a = 0; a < 2; ++a)
                for (int b = 0; b < 2; ++b) u += G[i][a] * g[a][b] * G[j][b];
              packed[((int64_t(oc / 2) * kWinogradXi + 4 * i + j) * c_in + ic) * kGemmMr + row] = float(u);
            }
        }
    }
}

size_t winograd_deconv_scratch_floats(const ConvTranspose2dShape& s) {
  // V [16][c_in][32] and M [2][16][8][32]: F(2x2, 3x3)'s layout for the same c_in.
  return winograd_scratch_floats(Conv2dShape{s.n, s.c_in, s.h, s.w, s.c_out, 3, 3, 1, 1});
}

void conv_transpose2d_f32_winograd_scalar(const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                          const ThreadSplit& t, float* scratch) {
  const GemmConvGeom tg = winograd_deconv_tile_geom(s);
  const GemmShare share = gemm_share(tg, t);
  const int64_t tiles = tg.cols(), per_img = int64_t(tg.out_h) * tg.out_w, plane = int64_t(s.h) * s.w;
  const int oh = s.out_h(), ow = s.out_w();
  float* v = scratch;  // [16][c_in] for one tile
  for (int64_t tile = share.panels.begin * kGemmNr; tile < std::min(tiles, share.panels.end * kGemmNr); ++tile) {
    const int img = int(tile / per_img), ty = int(tile % per_img / tg.out_w), tx = int(tile % per_img % tg.out_w);
    for (int ic = 0; ic < s.c_in; ++ic) {
      const float* chan = a.src + (int64_t(img) * s.c_in + ic) * plane;
      float d[4][4];
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) {
          const int y = 3 * ty - 1 + r, x = 3 * tx - 1 + c;
          d[r][c] = y >= 0 && y < s.h && x >= 0 && x < s.w ? chan[int64_t(y) * s.w + x] : 0.f;
        }
      float vt[kWinogradXi];
      winograd_input_tile(d, vt);
      for (int xi = 0; xi < kWinogradXi; ++xi) v[int64_t(xi) * s.c_in + ic] = vt[xi];
    }
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = 2 * int(b) + r / 4, py = r % 4 / 2, px = r % 2;
        if (oc >= s.c_out) break;
        float m[kWinogradXi];
        winograd_row_dots(a.weights, b, r, kWinogradXi, s.c_in, v, m);
        float y[3][3];
        winograd32_output_tile(m, y);
        for (int jy = 0; jy < 3; ++jy)
          for (int jx = 0; jx < 3; ++jx) {
            // Phase parity 0 holds outputs 6 t + 2 j, parity 1 outputs 6 t - 1 + 2 j.
            const int oy = 6 * ty + 2 * jy - py, ox = 6 * tx + 2 * jx - px;
            if (oy < 0 || oy >= oh || ox < 0 || ox >= ow) continue;  // the grid's cropped border
            float out = y[jy][jx] + (a.bias ? a.bias[oc] : 0.f);
            if (a.act == Activation::relu) out = out > 0.f ? out : 0.f;
            else if (a.act == Activation::sigmoid) out = 1.f / (1.f + std::exp(-out));
            a.dst[(int64_t(img) * s.c_out + oc) * oh * ow + int64_t(oy) * ow + ox] = out;
          }
      }
  }
}

void conv_transpose2d_f32_winograd(Isa isa, const ConvTranspose2dShape& s, const ConvTranspose2dArgs& a,
                                   const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return conv_transpose2d_f32_winograd_avx512(s, a, t, scratch);
#endif
  (void)isa;
  conv_transpose2d_f32_winograd_scalar(s, a, t, scratch);
}

}  // namespace m2d

// ISA-neutral half of the Winograd F(2x2, 3x3) engine (winograd.h): which shapes it takes, the
// weight transform, the scratch size, the scalar engine and the dispatch. The panels, segments
// and the work split are the GEMM engine's (conv2d_pack.h), applied to the grid of 2x2 tiles.
#include "kernels/winograd/winograd.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/winograd/winograd_tiles.h"

namespace m2d {

bool winograd_applies(const Conv2dShape& s, std::string* why_not) {
  const char* no = nullptr;
  if (s.kh != 3 || s.kw != 3 || s.stride != 1 || s.pad != 1) no = "not a 3x3 stride-1 pad-1 convolution";
  else if (s.h % 2 != 0 || s.w % 2 != 0) no = "odd plane (2x2 tiles)";
  else if (s.h < 8 || s.w < 8) no = "plane under 8x8 (too few tiles per panel)";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

size_t winograd_packed_floats(int c_out, int c_in) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * kWinogradXi * size_t(c_in) * kGemmMr;
}

void winograd_pack_oihw(int c_out, int c_in, const float* oihw, float* packed) {
  static const double G[4][3] = {{1, 0, 0}, {0.5, 0.5, 0.5}, {0.5, -0.5, 0.5}, {0, 0, 1}};
  std::fill(packed, packed + winograd_packed_floats(c_out, c_in), 0.f);
  for (int oc = 0; oc < c_out; ++oc)
    for (int ic = 0; ic < c_in; ++ic) {
      const float* g = oihw + (int64_t(oc) * c_in + ic) * 9;
      double gg[4][3];  // G g
      for (int i = 0; i < 4; ++i)
        for (int c = 0; c < 3; ++c) gg[i][c] = G[i][0] * g[c] + G[i][1] * g[3 + c] + G[i][2] * g[6 + c];
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
          const double u = gg[i][0] * G[j][0] + gg[i][1] * G[j][1] + gg[i][2] * G[j][2];  // (G g G^T)[i][j]
          const int b = oc / kGemmMr, r = oc % kGemmMr;
          packed[((int64_t(b) * kWinogradXi + 4 * i + j) * c_in + ic) * kGemmMr + r] = float(u);
        }
    }
}

void winograd_pack_transposed(int c_in, int c_out, const float* iohw, float* packed) {
  std::vector<float> oihw(size_t(c_out) * size_t(c_in) * 9);
  for (int oc = 0; oc < c_out; ++oc)
    for (int ic = 0; ic < c_in; ++ic)
      for (int t = 0; t < 9; ++t) oihw[(size_t(oc) * c_in + ic) * 9 + t] = iohw[(size_t(ic) * c_out + oc) * 9 + (8 - t)];
  winograd_pack_oihw(c_out, c_in, oihw.data(), packed);
}

size_t winograd_scratch_floats(const Conv2dShape& s) {
  // V of one panel [16][c_in][32] and M of two row blocks [2][16][8][32] (narrow panels pair them).
  return size_t(kWinogradXi) * size_t(winograd_v_stride(s.c_in)) + 2 * size_t(kWinogradXi) * kGemmMr * kGemmNr;
}

GemmConvGeom winograd_tile_geom(const Conv2dShape& s) {
  GemmConvGeom g;
  g.n = s.n;
  g.c_in = s.c_in;
  g.h = s.h;
  g.w = s.w;
  g.c_out = s.c_out;
  g.kh = g.kw = 3;
  g.stride = 1;
  g.pad_y = g.pad_x = 1;
  g.out_h = s.h / 2;  // the tile grid: column = (img, ty, tx)
  g.out_w = s.w / 2;
  return g;
}

void conv2d_f32_winograd_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const GemmConvGeom tg = winograd_tile_geom(s);
  const GemmShare share = gemm_share(tg, t);
  const int64_t tiles = tg.cols(), per_img = int64_t(tg.out_h) * tg.out_w, plane = int64_t(s.h) * s.w;
  float* v = scratch;  // [16][c_in] for one tile
  for (int64_t tile = share.panels.begin * kGemmNr; tile < std::min(tiles, share.panels.end * kGemmNr); ++tile) {
    const int img = int(tile / per_img), ty = int(tile % per_img / tg.out_w), tx = int(tile % per_img % tg.out_w);
    for (int ic = 0; ic < s.c_in; ++ic) {
      const float* chan = a.src + (int64_t(img) * s.c_in + ic) * plane;
      float d[4][4];
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) {
          const int y = 2 * ty - 1 + r, x = 2 * tx - 1 + c;
          d[r][c] = y >= 0 && y < s.h && x >= 0 && x < s.w ? chan[int64_t(y) * s.w + x] : 0.f;
        }
      float vt[16];
      winograd_input_tile(d, vt);
      for (int xi = 0; xi < kWinogradXi; ++xi) v[int64_t(xi) * s.c_in + ic] = vt[xi];
    }
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = int(b) * kGemmMr + r;
        if (oc >= s.c_out) break;
        float m[16];
        for (int xi = 0; xi < kWinogradXi; ++xi) {
          const float* u = a.weights + (b * kWinogradXi + xi) * s.c_in * kGemmMr + r;
          float acc = 0.f;
          for (int ic = 0; ic < s.c_in; ++ic) acc += u[int64_t(ic) * kGemmMr] * v[int64_t(xi) * s.c_in + ic];
          m[xi] = acc;
        }
        float y[2][2];
        winograd_output_tile(m, y);
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const int64_t at = (int64_t(img) * s.c_out + oc) * plane + int64_t(2 * ty + dy) * s.w + 2 * tx + dx;
            float out = y[dy][dx] + (a.bias ? a.bias[oc] : 0.f);
            if (a.residual) out += a.residual[at];
            if (a.act == Activation::relu) out = out > 0.f ? out : 0.f;
            else if (a.act == Activation::sigmoid) out = 1.f / (1.f + std::exp(-out));
            a.dst[at] = out;
          }
      }
  }
}

void conv2d_f32_winograd(Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return conv2d_f32_winograd_avx512(s, a, t, scratch);
#endif
  (void)isa;
  conv2d_f32_winograd_scalar(s, a, t, scratch);
}

}  // namespace m2d

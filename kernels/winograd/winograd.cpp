// ISA-neutral half of the Winograd F(2x2, 3x3) engine (winograd.h): which shapes it takes, the
// weight transform, the scratch size, the scalar engine and the dispatch. The panels, segments
// and the work split are the GEMM engine's (conv2d_pack.h), applied to the grid of 2x2 tiles.
#include "kernels/winograd/winograd.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "kernels/conv2d/conv2d_pack.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/winograd/winograd_tiles.h"

namespace m2d {

namespace {

// [ceil(c_out/8)][xis][c_in][8], xis = 16 (F(2x2)) or 36 (F(4x4)).
size_t packed_floats_for(int xis, int c_out, int c_in) {
  return size_t((c_out + kGemmMr - 1) / kGemmMr) * size_t(xis) * size_t(c_in) * kGemmMr;
}

// V of one panel [xis][c_in][32] and M of two row blocks [2][xis][8][32] (narrow panels pair them).
size_t scratch_floats_for(int xis, int c_in) {
  return size_t(xis) * size_t(winograd_v_stride(c_in)) + 2 * size_t(xis) * kGemmMr * kGemmNr;
}

}  // namespace

bool winograd_applies(const Conv2dShape& s, std::string* why_not) {
  const char* no = nullptr;
  if (s.kh != 3 || s.kw != 3 || s.stride != 1 || s.pad != 1) no = "not a 3x3 stride-1 pad-1 convolution";
  else if (s.h % 2 != 0 || s.w % 2 != 0) no = "odd plane (2x2 tiles)";
  else if (s.h < 8 || s.w < 8) no = "plane under 8x8 (too few tiles per panel)";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

size_t winograd_packed_floats(int c_out, int c_in) { return packed_floats_for(kWinogradXi, c_out, c_in); }

namespace {

// U = G g G^T per (output, input channel), G alpha x 3, in double, rounded once; packed
// [ceil(c_out/8)][alpha^2][c_in][8].
void pack_transform(const double (*G)[3], int alpha, int c_out, int c_in, const float* oihw, float* packed) {
  const int xis = alpha * alpha;
  std::fill(packed, packed + size_t((c_out + kGemmMr - 1) / kGemmMr) * xis * size_t(c_in) * kGemmMr, 0.f);
  for (int oc = 0; oc < c_out; ++oc)
    for (int ic = 0; ic < c_in; ++ic) {
      const float* g = oihw + (int64_t(oc) * c_in + ic) * 9;
      double gg[6][3];  // G g
      for (int i = 0; i < alpha; ++i)
        for (int c = 0; c < 3; ++c) gg[i][c] = G[i][0] * g[c] + G[i][1] * g[3 + c] + G[i][2] * g[6 + c];
      for (int i = 0; i < alpha; ++i)
        for (int j = 0; j < alpha; ++j) {
          const double u = gg[i][0] * G[j][0] + gg[i][1] * G[j][1] + gg[i][2] * G[j][2];  // (G g G^T)[i][j]
          const int b = oc / kGemmMr, r = oc % kGemmMr;
          packed[((int64_t(b) * xis + alpha * i + j) * c_in + ic) * kGemmMr + r] = float(u);
        }
    }
}

// A ConvTranspose2d k3 s1 p1 weight [c_in][c_out][3][3] as the equivalent 3x3 convolution's OIHW:
// the kernel flipped, the channel axes swapped.
std::vector<float> transposed_as_oihw(int c_in, int c_out, const float* iohw) {
  std::vector<float> oihw(size_t(c_out) * size_t(c_in) * 9);
  for (int oc = 0; oc < c_out; ++oc)
    for (int ic = 0; ic < c_in; ++ic)
      for (int t = 0; t < 9; ++t) oihw[(size_t(oc) * c_in + ic) * 9 + t] = iohw[(size_t(ic) * c_out + oc) * 9 + (8 - t)];
  return oihw;
}

const double kG2[4][3] = {{1, 0, 0}, {0.5, 0.5, 0.5}, {0.5, -0.5, 0.5}, {0, 0, 1}};
const double kG4[6][3] = {{1, 0, 0},
                          {1.0 / 3, 1.0 / 3, 1.0 / 3},
                          {-1.0 / 3, 1.0 / 3, -1.0 / 3},
                          {-16.0 / 15, -8.0 / 15, -4.0 / 15},
                          {1.0 / 15, -2.0 / 15, 4.0 / 15},
                          {0, 0, 1}};

}  // namespace

void winograd_pack_oihw(int c_out, int c_in, const float* oihw, float* packed) {
  pack_transform(kG2, 4, c_out, c_in, oihw, packed);
}

void winograd_pack_transposed(int c_in, int c_out, const float* iohw, float* packed) {
  winograd_pack_oihw(c_out, c_in, transposed_as_oihw(c_in, c_out, iohw).data(), packed);
}

size_t winograd_scratch_floats(const Conv2dShape& s) { return scratch_floats_for(kWinogradXi, s.c_in); }

GemmConvGeom winograd_tile_geom(const Conv2dShape& s, int tile) {
  GemmConvGeom g;
  g.n = s.n;
  g.c_in = s.c_in;
  g.h = s.h;
  g.w = s.w;
  g.c_out = s.c_out;
  g.kh = g.kw = 3;
  g.stride = 1;
  g.pad_y = g.pad_x = 1;
  g.out_h = s.h / tile;  // the tile grid: column = (img, ty, tx)
  g.out_w = s.w / tile;
  return g;
}

namespace {

// Bf16: V rounded to bf16, a.weights holds winograd_bf16_pack_oihw's pairs (as uint16), and each
// dot product runs in vdpbf16ps order (kernels/gemm_bf16/gemm_bf16.h).
void bf16_row_dots(const uint16_t* u, int64_t b, int r, int xis, int c_in, const float* v, float* m) {
  const int64_t pairs = gemm_bf16_pairs(c_in);
  for (int xi = 0; xi < xis; ++xi) {
    const float* vx = v + int64_t(xi) * c_in;
    float acc = 0.f;
    for (int64_t p = 0; p < pairs; ++p) {
      const uint16_t* w = u + (((b * xis + xi) * pairs + p) * kGemmMr + r) * 2;
      acc = bf16_ftz(acc + bf16_value(w[1]) * (2 * p + 1 < c_in ? vx[2 * p + 1] : 0.f));
      acc = bf16_ftz(acc + bf16_value(w[0]) * vx[2 * p]);
    }
    m[xi] = acc;
  }
}

// The scalar engine of either tile size: per tile, V of every channel, then per output channel
// the alpha^2 dot products over c_in and the output transform.
template <int Tile, bool Bf16 = false>
void scalar_engine(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  constexpr int alpha = Tile + 2, xis = alpha * alpha;
  const GemmConvGeom tg = winograd_tile_geom(s, Tile);
  const GemmShare share = gemm_share(tg, t);
  const int64_t tiles = tg.cols(), per_img = int64_t(tg.out_h) * tg.out_w, plane = int64_t(s.h) * s.w;
  float* v = scratch;  // [xis][c_in] for one tile
  for (int64_t tile = share.panels.begin * kGemmNr; tile < std::min(tiles, share.panels.end * kGemmNr); ++tile) {
    const int img = int(tile / per_img), ty = int(tile % per_img / tg.out_w), tx = int(tile % per_img % tg.out_w);
    for (int ic = 0; ic < s.c_in; ++ic) {
      const float* chan = a.src + (int64_t(img) * s.c_in + ic) * plane;
      float d[alpha][alpha];
      for (int r = 0; r < alpha; ++r)
        for (int c = 0; c < alpha; ++c) {
          const int y = Tile * ty - 1 + r, x = Tile * tx - 1 + c;
          d[r][c] = y >= 0 && y < s.h && x >= 0 && x < s.w ? chan[int64_t(y) * s.w + x] : 0.f;
        }
      float vt[xis];
      if constexpr (Tile == 2) winograd_input_tile(d, vt);
      else winograd43_input_tile(d, vt);
      for (int xi = 0; xi < xis; ++xi) v[int64_t(xi) * s.c_in + ic] = Bf16 ? bf16_value(bf16_round(vt[xi])) : vt[xi];
    }
    for (int64_t b = share.row_blocks.begin; b < share.row_blocks.end; ++b)
      for (int r = 0; r < kGemmMr; ++r) {
        const int oc = int(b) * kGemmMr + r;
        if (oc >= s.c_out) break;
        float m[xis];
        if constexpr (Bf16) bf16_row_dots(reinterpret_cast<const uint16_t*>(a.weights), b, r, xis, s.c_in, v, m);
        else winograd_row_dots(a.weights, b, r, xis, s.c_in, v, m);
        float y[Tile][Tile];
        if constexpr (Tile == 2) winograd_output_tile(m, y);
        else winograd43_output_tile(m, y);
        for (int dy = 0; dy < Tile; ++dy)
          for (int dx = 0; dx < Tile; ++dx) {
            const int64_t at = (int64_t(img) * s.c_out + oc) * plane + int64_t(Tile * ty + dy) * s.w + Tile * tx + dx;
            float out = y[dy][dx] + (a.bias ? a.bias[oc] : 0.f);
            if (a.residual) out += a.residual[at];
            if (a.act == Activation::relu) out = out > 0.f ? out : 0.f;
            else if (a.act == Activation::sigmoid) out = 1.f / (1.f + std::exp(-out));
            a.dst[at] = out;
          }
      }
  }
}

}  // namespace

void conv2d_f32_winograd_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  scalar_engine<2>(s, a, t, scratch);
}

void conv2d_f32_winograd(Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return conv2d_f32_winograd_avx512(s, a, t, scratch);
#endif
  (void)isa;
  conv2d_f32_winograd_scalar(s, a, t, scratch);
}

// ---- F(4x4, 3x3) ----

bool winograd43_applies(const Conv2dShape& s, std::string* why_not) {
  const char* no = nullptr;
  if (s.kh != 3 || s.kw != 3 || s.stride != 1 || s.pad != 1) no = "not a 3x3 stride-1 pad-1 convolution";
  else if (s.h % 4 != 0 || s.w % 4 != 0) no = "plane not in multiples of 4 (4x4 tiles)";
  else if (s.h < 16 || s.w < 16) no = "plane under 16x16 (too few tiles per panel)";
  else if (s.c_in > 128) no = "more than 128 input channels (V of a panel would leave L2)";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

size_t winograd43_packed_floats(int c_out, int c_in) { return packed_floats_for(kWinograd43Xi, c_out, c_in); }

void winograd43_pack_oihw(int c_out, int c_in, const float* oihw, float* packed) {
  pack_transform(kG4, 6, c_out, c_in, oihw, packed);
}

void winograd43_pack_transposed(int c_in, int c_out, const float* iohw, float* packed) {
  winograd43_pack_oihw(c_out, c_in, transposed_as_oihw(c_in, c_out, iohw).data(), packed);
}

size_t winograd43_scratch_floats(const Conv2dShape& s) { return scratch_floats_for(kWinograd43Xi, s.c_in); }

void conv2d_f32_winograd43_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  scalar_engine<4>(s, a, t, scratch);
}

void conv2d_f32_winograd43(Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return conv2d_f32_winograd43_avx512(s, a, t, scratch);
#endif
  (void)isa;
  conv2d_f32_winograd43_scalar(s, a, t, scratch);
}

// ---- the choice ----

WinogradTile winograd_tile_for(const Conv2dShape& s) {
  if (winograd43_applies(s, nullptr)) return WinogradTile::f4x4;
  return winograd_applies(s, nullptr) ? WinogradTile::f2x2 : WinogradTile::none;
}

size_t winograd_packed_floats(WinogradTile tile, int c_out, int c_in) {
  return tile == WinogradTile::f4x4 ? winograd43_packed_floats(c_out, c_in) : winograd_packed_floats(c_out, c_in);
}

void winograd_pack_oihw(WinogradTile tile, int c_out, int c_in, const float* oihw, float* packed) {
  if (tile == WinogradTile::f4x4) winograd43_pack_oihw(c_out, c_in, oihw, packed);
  else winograd_pack_oihw(c_out, c_in, oihw, packed);
}

void winograd_pack_transposed(WinogradTile tile, int c_in, int c_out, const float* iohw, float* packed) {
  if (tile == WinogradTile::f4x4) winograd43_pack_transposed(c_in, c_out, iohw, packed);
  else winograd_pack_transposed(c_in, c_out, iohw, packed);
}

size_t winograd_scratch_floats(WinogradTile tile, const Conv2dShape& s) {
  return tile == WinogradTile::f4x4 ? winograd43_scratch_floats(s) : winograd_scratch_floats(s);
}

void conv2d_f32_winograd(WinogradTile tile, Isa isa, const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t,
                         float* scratch) {
  if (tile == WinogradTile::f4x4) conv2d_f32_winograd43(isa, s, a, t, scratch);
  else conv2d_f32_winograd(isa, s, a, t, scratch);
}

void conv2d_bf16_winograd_scalar(WinogradTile tile, const Conv2dShape& s, const GemmBf16Args& a, const ThreadSplit& t,
                                 float* scratch) {
  const Conv2dArgs ca{a.src, reinterpret_cast<const float*>(a.packed), a.bias, a.residual, a.dst, a.act};
  if (tile == WinogradTile::f4x4) scalar_engine<4, true>(s, ca, t, scratch);
  else scalar_engine<2, true>(s, ca, t, scratch);
}

}  // namespace m2d

// Direct narrow transposed convolution, AVX2 + FMA (deconv_narrow.h): the AVX-512 engine's loop
// on 8-lane vectors (vmaskmovps loads, unpack + vperm2f128 interleave for sx = 2).
// Checked against conv_transpose2d_f32_nchw_ref (tests/kernels/test_conv_transpose.cpp).
#include <immintrin.h>

#include <algorithm>

#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/eltwise/eltwise.h"

namespace m2d {
namespace {

struct RowArgs {
  const float* src_img;
  int64_t plane;
  int c_in, w, kx_dim;
  const DeconvNarrowTap* yt;
  int ny;
  const DeconvNarrowTap* xt;
  int nx;
  const float* packed;
};

template <int C, int V, int P>
void block(const RowArgs& r, int q0, float* out, int64_t qpad) {
  __m256 acc[P][C][V];
  for (int p = 0; p < P; ++p)
    for (int c = 0; c < C; ++c)
      for (int v = 0; v < V; ++v) acc[p][c][v] = _mm256_setzero_ps();
  const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i width = _mm256_set1_epi32(r.w);
  for (int ty = 0; ty < r.ny; ++ty) {
    const float* row = r.src_img + int64_t(r.yt[ty].off) * r.w;
    for (int tx = 0; tx < r.nx; ++tx) {
      const int base = q0 + r.xt[tx].off;
      __m256i m[V];
      for (int v = 0; v < V; ++v) {
        const __m256i idx = _mm256_add_epi32(_mm256_set1_epi32(base + 8 * v), iota);
        m[v] = _mm256_and_si256(_mm256_cmpgt_epi32(idx, _mm256_set1_epi32(-1)), _mm256_cmpgt_epi32(width, idx));
      }
      const float* wk = r.packed + (int64_t(r.yt[ty].k) * r.kx_dim + r.xt[tx].k) * r.c_in * C;
      const float* s = row + base;
      int ci = 0;
      for (; ci + P <= r.c_in; ci += P) {
#pragma GCC unroll 2
        for (int p = 0; p < P; ++p) {
          const float* sp = s + int64_t(ci + p) * r.plane;
          __m256 x[V];
          for (int v = 0; v < V; ++v) x[v] = _mm256_maskload_ps(sp + 8 * v, m[v]);
          for (int c = 0; c < C; ++c) {
            const __m256 wv = _mm256_broadcast_ss(wk + (ci + p) * C + c);
            for (int v = 0; v < V; ++v) acc[p][c][v] = _mm256_fmadd_ps(wv, x[v], acc[p][c][v]);
          }
        }
      }
      for (; ci < r.c_in; ++ci) {
        const float* sp = s + int64_t(ci) * r.plane;
        __m256 x[V];
        for (int v = 0; v < V; ++v) x[v] = _mm256_maskload_ps(sp + 8 * v, m[v]);
        for (int c = 0; c < C; ++c) {
          const __m256 wv = _mm256_broadcast_ss(wk + ci * C + c);
          for (int v = 0; v < V; ++v) acc[0][c][v] = _mm256_fmadd_ps(wv, x[v], acc[0][c][v]);
        }
      }
    }
  }
  for (int c = 0; c < C; ++c)
    for (int v = 0; v < V; ++v) {
      __m256 sum = acc[0][c][v];
      for (int p = 1; p < P; ++p) sum = _mm256_add_ps(sum, acc[p][c][v]);
      _mm256_store_ps(out + c * qpad + q0 + 8 * v, sum);
    }
}

inline __m256i first_lanes(int n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

inline __m256 finish(__m256 v, __m256 bias, Activation act) {
  v = _mm256_add_ps(v, bias);
  return act == Activation::relu ? _mm256_max_ps(v, _mm256_setzero_ps()) : v;
}

template <int C, int V, int P>
void run(const DeconvGeom& d, const float* src, const float* packed, const float* bias, float* dst, Activation act,
         const ThreadSplit& t, float* rowbuf) {
  const int oh = d.out_h(), ow = d.out_w();
  const int64_t plane = int64_t(d.h) * d.w;
  const int64_t qpad = (deconv_narrow_phase_outs(d, 0) + 63) / 64 * 64;
  const IndexRange rows = split_range(int64_t(d.n) * oh, t);
  DeconvNarrowTap yt[16], xt[16][16];
  int nx[16], outs[16];
  for (int b = 0; b < d.sx; ++b) nx[b] = deconv_narrow_xtaps(d, b, xt[b]), outs[b] = deconv_narrow_phase_outs(d, b);
  for (int64_t row = rows.begin; row < rows.end; ++row) {
    const int img = int(row / oh), oy = int(row % oh);
    RowArgs r{src + int64_t(img) * d.c_in * plane, plane, d.c_in, d.w, d.kx, yt, deconv_narrow_ytaps(d, oy, yt),
              nullptr, 0, packed};
    for (int b = 0; b < d.sx; ++b) {
      r.xt = xt[b];
      r.nx = nx[b];
      for (int q0 = 0; q0 < outs[b]; q0 += 8 * V) block<C, V, P>(r, q0, rowbuf + b * C * qpad, qpad);
    }
    const bool vec_act = act != Activation::sigmoid;
    for (int c = 0; c < C; ++c) {
      float* out = dst + ((int64_t(img) * C + c) * oh + oy) * ow;
      const __m256 bv = _mm256_set1_ps(bias ? bias[c] : 0.f);
      const Activation va = vec_act ? act : Activation::none;
      if (d.sx == 1) {
        const float* ph = rowbuf + c * qpad;
        for (int q = 0; q < ow; q += 8)
          _mm256_maskstore_ps(out + q, first_lanes(ow - q), finish(_mm256_load_ps(ph + q), bv, va));
      } else if (d.sx == 2) {
        const float* p0 = rowbuf + c * qpad;
        const float* p1 = rowbuf + C * qpad + c * qpad;
        for (int q = 0; 2 * q < ow; q += 8) {
          const __m256 a = _mm256_load_ps(p0 + q), e = _mm256_load_ps(p1 + q);
          const __m256 u0 = _mm256_unpacklo_ps(a, e), u1 = _mm256_unpackhi_ps(a, e);
          _mm256_maskstore_ps(out + 2 * q, first_lanes(ow - 2 * q), finish(_mm256_permute2f128_ps(u0, u1, 0x20), bv, va));
          _mm256_maskstore_ps(out + 2 * q + 8, first_lanes(ow - 2 * q - 8),
                              finish(_mm256_permute2f128_ps(u0, u1, 0x31), bv, va));
        }
      } else {
        for (int ox = 0; ox < ow; ++ox)
          out[ox] = activate_ref(rowbuf[(ox % d.sx) * C * qpad + c * qpad + ox / d.sx] + (bias ? bias[c] : 0.f), va);
      }
      if (!vec_act)
        for (int ox = 0; ox < ow; ++ox) out[ox] = activate_ref(out[ox], act);
    }
  }
}

}  // namespace

void deconv_narrow_f32_avx2(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                            float* dst, Activation act, const ThreadSplit& t, float* scratch) {
  switch (d.c_out) {
    case 1: return run<1, 4, 2>(d, src, packed, bias, dst, act, t, scratch);
    case 2: return run<2, 2, 2>(d, src, packed, bias, dst, act, t, scratch);
    case 3: return run<3, 1, 2>(d, src, packed, bias, dst, act, t, scratch);
    case 4: return run<4, 1, 2>(d, src, packed, bias, dst, act, t, scratch);
    case 5: return run<5, 1, 1>(d, src, packed, bias, dst, act, t, scratch);
    case 6: return run<6, 1, 1>(d, src, packed, bias, dst, act, t, scratch);
    default: return run<7, 1, 1>(d, src, packed, bias, dst, act, t, scratch);
  }
}

}  // namespace m2d

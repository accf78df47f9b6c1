// Direct narrow transposed convolution, AVX-512 (deconv_narrow.h). Per output row, blocks of
// V x 16 phase outputs of both x-phases at once (sx = 2; one at a time otherwise):
// P x NB x C x V zmm accumulators (P = 2 chains over even / odd c_in), per c_in, tap and phase
// V masked loads of the input row and C broadcasts of the weights.
// The phase rows land in a per-thread row buffer; sx = 2 rows are interleaved with vpermt2ps.
// Checked against conv_transpose2d_f32_nchw_ref (tests/kernels/test_conv_transpose.cpp).
#include <immintrin.h>

#include <algorithm>
#include <type_traits>

#include "kernels/conv_transpose2d/deconv_narrow.h"
#include "kernels/eltwise/eltwise.h"

namespace m2d {
namespace {

struct RowArgs {
  const float* rows[16];  // per y tap: its input row of channel 0 (the ring slot)
  int64_t ci_stride;      // floats from one channel's row to the next
  int c_in, w, kx_dim;
  const DeconvNarrowTap* yt;
  int ny;
  const DeconvNarrowTap* xt[2];  // the x taps of the NB phases this pass computes
  int nx[2];
  const float* packed;  // [ky][kx][c_in][C]
};

// out[(b * C + co) * qpad + q0 + lane], lanes [0, 16V), for the NB x-phases b of one output row.
// c_in is the outer loop: a channel's input rows are reused by every tap and phase while in L1.
// NX > 0: every phase has NX x taps, known at compile time (the tap loops unroll and the
// accumulators stay in registers); NX = 0: r.nx at run time.
template <int C, int V, int P, int NB, int NX>
void block(const RowArgs& r, int q0, float* out, int64_t qpad) {
  __m512 acc[P][NB][C][V];
  for (int p = 0; p < P; ++p)
    for (int b = 0; b < NB; ++b)
      for (int c = 0; c < C; ++c)
        for (int v = 0; v < V; ++v) acc[p][b][c][v] = _mm512_setzero_ps();
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i width = _mm512_set1_epi32(r.w);
  __mmask16 masks[NB][16][V];
  const float* wk[16][NB][16];  // [ty][b][tx]: the tap's weights, [c_in][C]
  for (int b = 0; b < NB; ++b)
    for (int tx = 0; tx < (NX ? NX : r.nx[b]); ++tx) {
      for (int v = 0; v < V; ++v) {
        const __m512i idx = _mm512_add_epi32(_mm512_set1_epi32(q0 + r.xt[b][tx].off + 16 * v), iota);
        masks[b][tx][v] = _mm512_cmpge_epi32_mask(idx, _mm512_setzero_si512()) & _mm512_cmplt_epi32_mask(idx, width);
      }
      for (int ty = 0; ty < r.ny; ++ty)
        wk[ty][b][tx] = r.packed + (int64_t(r.yt[ty].k) * r.kx_dim + r.xt[b][tx].k) * r.c_in * C;
    }
  const auto step = [&](int ci, auto chain) {  // chain: std::integral_constant, so acc stays in registers
    constexpr int p = decltype(chain)::value;
    for (int ty = 0; ty < r.ny; ++ty) {
      const float* row = r.rows[ty] + int64_t(ci) * r.ci_stride + q0;
      for (int b = 0; b < NB; ++b)
        for (int tx = 0; tx < (NX ? NX : r.nx[b]); ++tx) {
          const float* s = row + r.xt[b][tx].off;
          __m512 x[V];
          for (int v = 0; v < V; ++v) x[v] = _mm512_maskz_loadu_ps(masks[b][tx][v], s + 16 * v);
          const float* w = wk[ty][b][tx] + ci * C;
          for (int c = 0; c < C; ++c) {
            const __m512 wv = _mm512_set1_ps(w[c]);
            for (int v = 0; v < V; ++v) acc[p][b][c][v] = _mm512_fmadd_ps(wv, x[v], acc[p][b][c][v]);
          }
        }
    }
  };
  int ci = 0;
  for (; ci + P <= r.c_in; ci += P) {
    step(ci, std::integral_constant<int, 0>{});
    if (P == 2) step(ci + 1, std::integral_constant<int, P - 1>{});
  }
  for (; ci < r.c_in; ++ci) step(ci, std::integral_constant<int, 0>{});
  for (int b = 0; b < NB; ++b)
    for (int c = 0; c < C; ++c)
      for (int v = 0; v < V; ++v) {
        __m512 sum = acc[0][b][c][v];
        for (int p = 1; p < P; ++p) sum = _mm512_add_ps(sum, acc[p][b][c][v]);
        _mm512_store_ps(out + (b * C + c) * qpad + q0 + 16 * v, sum);
      }
}

inline __mmask16 first_lanes(int n) { return n >= 16 ? __mmask16(0xffff) : n <= 0 ? __mmask16(0) : __mmask16((1u << n) - 1u); }

inline __m512 finish(__m512 v, __m512 bias, Activation act) {
  v = _mm512_add_ps(v, bias);
  return act == Activation::relu ? _mm512_maskz_max_ps(__mmask16(0xffff), v, _mm512_setzero_ps()) : v;
}

template <int C, int V, int P>
void run(const DeconvGeom& d, const float* src, const float* packed, const float* bias, float* dst, Activation act,
         const ThreadSplit& t, float* rowbuf) {
  const int oh = d.out_h(), ow = d.out_w();
  const int64_t qpad = (deconv_narrow_phase_outs(d, 0) + 63) / 64 * 64;
  const IndexRange rows = split_range(int64_t(d.n) * oh, t);
  float* ring = rowbuf + C * d.sx * qpad;
  const int64_t ring_stride = deconv_narrow_row_stride(d);
  int64_t tags[17];
  for (int64_t& tag : tags) tag = -1;
  DeconvNarrowTap yt[16], xt[16][16];
  int nx[16], outs[16];
  for (int b = 0; b < d.sx; ++b) nx[b] = deconv_narrow_xtaps(d, b, xt[b]), outs[b] = deconv_narrow_phase_outs(d, b);
  const __m512i lo_idx = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
  const __m512i hi_idx = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
  for (int64_t row = rows.begin; row < rows.end; ++row) {
    const int img = int(row / oh), oy = int(row % oh);
    RowArgs r{{}, ring_stride, d.c_in, d.w, d.kx, yt, deconv_narrow_ytaps(d, oy, yt), {xt[0], xt[0]}, {nx[0], 0}, packed};
    for (int ty = 0; ty < r.ny; ++ty) r.rows[ty] = deconv_narrow_load_row(d, src, img, yt[ty].off, ring, tags);
    if (d.sx == 2) {  // both x-phases in one pass over c_in
      r.xt[1] = xt[1];
      r.nx[1] = nx[1];
      for (int q0 = 0; q0 < outs[0]; q0 += 16 * V) {
        if (nx[0] == 2 && nx[1] == 2) block<C, V, P, 2, 2>(r, q0, rowbuf, qpad);  // k4 s2
        else block<C, V, P, 2, 0>(r, q0, rowbuf, qpad);
      }
    } else {
      for (int b = 0; b < d.sx; ++b) {
        r.xt[0] = xt[b];
        r.nx[0] = nx[b];
        for (int q0 = 0; q0 < outs[b]; q0 += 16 * V) {
          if (nx[b] == 3) block<C, V, P, 1, 3>(r, q0, rowbuf + b * C * qpad, qpad);  // k3 s1
          else block<C, V, P, 1, 0>(r, q0, rowbuf + b * C * qpad, qpad);
        }
      }
    }
    const bool vec_act = act != Activation::sigmoid;
    for (int c = 0; c < C; ++c) {
      float* out = dst + ((int64_t(img) * C + c) * oh + oy) * ow;
      const __m512 bv = _mm512_set1_ps(bias ? bias[c] : 0.f);
      const Activation va = vec_act ? act : Activation::none;
      if (d.sx == 1) {
        const float* ph = rowbuf + c * qpad;
        for (int q = 0; q < ow; q += 16)
          _mm512_mask_storeu_ps(out + q, first_lanes(ow - q), finish(_mm512_load_ps(ph + q), bv, va));
      } else if (d.sx == 2) {
        const float* p0 = rowbuf + c * qpad;
        const float* p1 = rowbuf + C * qpad + c * qpad;
        for (int q = 0; 2 * q < ow; q += 16) {
          const __m512 a = _mm512_load_ps(p0 + q), e = _mm512_load_ps(p1 + q);
          _mm512_mask_storeu_ps(out + 2 * q, first_lanes(ow - 2 * q),
                                finish(_mm512_permutex2var_ps(a, lo_idx, e), bv, va));
          _mm512_mask_storeu_ps(out + 2 * q + 16, first_lanes(ow - 2 * q - 16),
                                finish(_mm512_permutex2var_ps(a, hi_idx, e), bv, va));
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

void deconv_narrow_f32_avx512(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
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

// Direct narrow transposed convolution: taps, packing, the scalar engine and the ISA switch
// (deconv_narrow.h). Compiled without ISA flags.
#include "kernels/conv_transpose2d/deconv_narrow.h"

#include <algorithm>
#include <cstring>

#include "kernels/eltwise/eltwise.h"

namespace m2d {
namespace {

// floor division and remainder for a possibly negative numerator, positive divisor
int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

bool deconv_narrow_applies(const DeconvGeom& d) {
  return d.c_out >= 1 && d.c_out <= kDeconvNarrowMaxCout && d.sx <= 16 && (d.ky + d.sy - 1) / d.sy <= 16 &&
         (d.kx + d.sx - 1) / d.sx <= 16;
}

size_t deconv_narrow_packed_floats(const DeconvGeom& d) { return size_t(d.ky) * d.kx * d.c_in * d.c_out; }

void deconv_narrow_pack(const DeconvGeom& d, const float* w, float* packed) {
  for (int ky = 0; ky < d.ky; ++ky)
    for (int kx = 0; kx < d.kx; ++kx)
      for (int ci = 0; ci < d.c_in; ++ci)
        for (int co = 0; co < d.c_out; ++co)
          packed[((int64_t(ky) * d.kx + kx) * d.c_in + ci) * d.c_out + co] =
              w[((int64_t(ci) * d.c_out + co) * d.ky + ky) * d.kx + kx];
}

int deconv_narrow_phase_outs(const DeconvGeom& d, int b) {
  const int out = d.out_w();
  return out > b ? (out - b + d.sx - 1) / d.sx : 0;
}

int deconv_narrow_row_slots(const DeconvGeom& d) { return (d.ky + d.sy - 1) / d.sy + 1; }
int deconv_narrow_row_stride(const DeconvGeom& d) { return (d.w + 15) / 16 * 16 + 16; }

size_t deconv_narrow_scratch_floats(const DeconvGeom& d) {
  const size_t qpad = size_t(deconv_narrow_phase_outs(d, 0) + 63) / 64 * 64;
  return size_t(d.c_out) * d.sx * qpad + size_t(deconv_narrow_row_slots(d)) * d.c_in * deconv_narrow_row_stride(d);
}

const float* deconv_narrow_load_row(const DeconvGeom& d, const float* src, int img, int iy, float* ring, int64_t* tags) {
  const int slots = deconv_narrow_row_slots(d), stride = deconv_narrow_row_stride(d);
  const int slot = iy % slots;
  float* rows = ring + int64_t(slot) * d.c_in * stride;
  const int64_t tag = int64_t(img) * d.h + iy;
  if (tags[slot] != tag) {
    const int64_t plane = int64_t(d.h) * d.w;
    const float* from = src + int64_t(img) * d.c_in * plane + int64_t(iy) * d.w;
    for (int ci = 0; ci < d.c_in; ++ci) std::memcpy(rows + int64_t(ci) * stride, from + ci * plane, sizeof(float) * d.w);
    tags[slot] = tag;
  }
  return rows;
}

int deconv_narrow_ytaps(const DeconvGeom& d, int oy, DeconvNarrowTap* taps) {
  int count = 0;
  for (int ky = 0; ky < d.ky; ++ky) {
    const int num = oy + d.py - ky;  // = iy * sy
    if (num < 0 || num % d.sy != 0) continue;
    const int iy = num / d.sy;
    if (iy < d.h) taps[count++] = {ky, iy};
  }
  return count;
}

int deconv_narrow_xtaps(const DeconvGeom& d, int b, DeconvNarrowTap* taps) {
  int count = 0;
  for (int kx = 0; kx < d.kx; ++kx) {
    const int num = b + d.px - kx;  // ix = q + num / sx for ox = q * sx + b
    if (((num % d.sx) + d.sx) % d.sx != 0) continue;
    taps[count++] = {kx, floor_div(num, d.sx)};
  }
  return count;
}

void deconv_narrow_f32_scalar(const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                              float* dst, Activation act, const ThreadSplit& t, float*) {
  const int oh = d.out_h(), ow = d.out_w();
  const int64_t plane = int64_t(d.h) * d.w;
  const IndexRange rows = split_range(int64_t(d.n) * oh, t);
  DeconvNarrowTap yt[16], xt[16];
  for (int64_t row = rows.begin; row < rows.end; ++row) {
    const int img = int(row / oh), oy = int(row % oh);
    const int ny = deconv_narrow_ytaps(d, oy, yt);
    const float* src_img = src + int64_t(img) * d.c_in * plane;
    for (int b = 0; b < d.sx; ++b) {
      const int nx = deconv_narrow_xtaps(d, b, xt), outs = deconv_narrow_phase_outs(d, b);
      for (int co = 0; co < d.c_out; ++co) {
        float* out = dst + ((int64_t(img) * d.c_out + co) * oh + oy) * ow;
        for (int q = 0; q < outs; ++q) {
          float acc = 0.f;
          for (int ci = 0; ci < d.c_in; ++ci)
            for (int ty = 0; ty < ny; ++ty)
              for (int tx = 0; tx < nx; ++tx) {
                const int ix = q + xt[tx].off;
                if (ix < 0 || ix >= d.w) continue;
                acc += packed[((int64_t(yt[ty].k) * d.kx + xt[tx].k) * d.c_in + ci) * d.c_out + co] *
                       src_img[ci * plane + int64_t(yt[ty].off) * d.w + ix];
              }
          out[q * d.sx + b] = activate_ref(acc + (bias ? bias[co] : 0.f), act);
        }
      }
    }
  }
}

void deconv_narrow_f32(Isa isa, const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                       float* dst, Activation act, const ThreadSplit& t, float* scratch) {
#if M2D_HAS_AVX512
  if (isa == Isa::avx512) return deconv_narrow_f32_avx512(d, src, packed, bias, dst, act, t, scratch);
#endif
#if M2D_HAS_AVX2
  if (isa == Isa::avx2 || isa == Isa::avx512) return deconv_narrow_f32_avx2(d, src, packed, bias, dst, act, t, scratch);
#endif
  deconv_narrow_f32_scalar(d, src, packed, bias, dst, act, t, scratch);
}

}  // namespace m2d

// ISA-neutral half of the single-input-channel convolution (conv2d_mono.h): the shapes it takes,
// where the phase rows lie, and the plain twin of the AVX-512 engine.
#include "kernels/conv2d_mono/conv2d_mono.h"

#include <algorithm>
#include <cmath>

#include "kernels/conv2d/conv2d_pack.h"

namespace m2d {
namespace {

constexpr int kMaxTaps = 64;

int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }  // b > 0

}  // namespace

bool conv2d_mono_applies(const Conv2dShape& s, std::string* why_not) {
  const char* no = nullptr;
  if (s.c_in != 1) no = "more than one input channel";
  else if (s.stride != 1 && s.stride != 2) no = "stride other than 1 or 2";
  else if (s.kh * s.kw > kMaxTaps) no = "more than 64 taps";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

MonoGeom conv2d_mono_geom(const Conv2dShape& s) {
  MonoGeom m;
  m.stride = s.stride;
  m.left = -floor_div(-s.pad, s.stride);               // tap kx = 0 of output column 0
  const int right = floor_div(s.kw - 1 - s.pad, s.stride);  // tap kw - 1, relative to the output column
  m.used = m.left + s.out_w() + std::max(right, 0);
  // A 32-lane tile starting at the last output column reads 31 columns past it.
  m.width = (m.used + 31 + 15) / 16 * 16;
  return m;
}

int64_t conv2d_mono_tap_offset(const Conv2dShape& s, const MonoGeom& m, int ky, int kx) {
  const int c = kx - s.pad, q = floor_div(c, s.stride), ph = c - q * s.stride;
  return int64_t(ky * s.stride + ph) * m.width + m.left + q;
}

size_t conv2d_mono_scratch_floats(const Conv2dShape& s) {
  return size_t(s.kh) * size_t(s.stride) * size_t(conv2d_mono_geom(s).width);
}

bool conv2d_mono_maxpool_applies(const Conv2dShape& s, const Maxpool2dShape& p, std::string* why_not) {
  if (!conv2d_mono_applies(s, why_not)) return false;
  const char* no = nullptr;
  if (p.k != 3 || p.stride != 2 || p.pad != 1) no = "pool other than 3x3 stride 2 pad 1";
  else if (p.c != s.c_out || p.h != s.out_h() || p.w != s.out_w()) no = "pool shape is not the convolution's output";
  else if (s.out_h() % 2 != 0 || s.out_w() % 32 != 0) no = "output rows odd or columns not a multiple of 32";
  if (no && why_not) *why_not = no;
  return no == nullptr;
}

size_t conv2d_mono_maxpool_scratch_floats(const Conv2dShape& s) {
  const size_t rows = (conv2d_mono_scratch_floats(s) + 15) / 16 * 16;  // the phase rows, then the ring
  return rows + 3 * size_t(s.c_out) * size_t(s.out_w() / 2);  // the ring of horizontally pooled rows
}

void conv2d_f32_mono_scalar(const Conv2dShape& s, const Conv2dArgs& a, const ThreadSplit& t, float* scratch) {
  const MonoGeom m = conv2d_mono_geom(s);
  const int oh = s.out_h(), ow = s.out_w(), taps = s.kh * s.kw;
  int64_t off[kMaxTaps];
  for (int ky = 0; ky < s.kh; ++ky)
    for (int kx = 0; kx < s.kw; ++kx) off[ky * s.kw + kx] = conv2d_mono_tap_offset(s, m, ky, kx);
  const IndexRange rows = split_range(int64_t(s.n) * oh, t);
  for (int64_t row = rows.begin; row < rows.end; ++row) {
    const int img = int(row / oh), oy = int(row % oh);
    const float* plane = a.src + int64_t(img) * s.h * s.w;
    for (int ky = 0; ky < s.kh; ++ky) {  // the phase rows of this output row
      const int y = oy * s.stride + ky - s.pad;
      for (int ph = 0; ph < s.stride; ++ph) {
        float* prow = scratch + int64_t(ky * s.stride + ph) * m.width;
        for (int j = 0; j < m.width; ++j) {
          const int x = s.stride * (j - m.left) + ph;
          prow[j] = y >= 0 && y < s.h && x >= 0 && x < s.w ? plane[int64_t(y) * s.w + x] : 0.f;
        }
      }
    }
    for (int oc = 0; oc < s.c_out; ++oc) {
      const float* w = a.weights + int64_t(oc / kGemmMr) * taps * kGemmMr + oc % kGemmMr;
      const int64_t at = ((int64_t(img) * s.c_out + oc) * oh + oy) * ow;
      for (int ox = 0; ox < ow; ++ox) {
        float acc = 0.f;
        for (int k = 0; k < taps; ++k) acc = std::fma(w[k * kGemmMr], scratch[off[k] + ox], acc);
        if (a.bias) acc += a.bias[oc];
        if (a.residual) acc += a.residual[at + ox];
        if (a.act == Activation::relu) acc = acc > 0.f ? acc : 0.f;
        else if (a.act == Activation::sigmoid) acc = 1.f / (1.f + std::exp(-acc));
        a.dst[at + ox] = acc;
      }
    }
  }
}

}  // namespace m2d

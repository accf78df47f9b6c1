// Phase decomposition of transposed convolutions onto the implicit-GEMM engine.
//
// Per axis (kernel k, stride s, pad p), output o = q*s + a reads the taps kk with
// (a + p - kk) mod s == 0: kk = r + t*s, r = (a + p) mod s, t = 0..T-1, T = ceil((k - r) / s),
// from input i = q + d - t, d = (a + p - r) / s. As an ordinary convolution with tap t' = T-1-t
// that is i = q - (T-1-d) + t': kernel T, stride 1, pad T-1-d (negative pads are fine for the
// engine), weight kk = r + (T-1-t')*s. The phase has ceil((out - a) / s) outputs.
#include "kernels/conv_transpose2d/conv_transpose2d_pack.h"

#include <algorithm>

#include <string>

#include "common/error.h"

namespace m2d {
namespace {

struct AxisPhase {
  int r, taps, pad, outs;
};

AxisPhase axis_phase(int in, int k, int s, int p, int a) {
  const int out = (in - 1) * s - 2 * p + k;
  AxisPhase ph;
  ph.r = (a + p) % s;
  ph.taps = ph.r < k ? (k - ph.r + s - 1) / s : 0;
  const int d = (a + p - ph.r) / s;
  ph.pad = ph.taps - 1 - d;
  ph.outs = out > a ? (out - a + s - 1) / s : 0;
  return ph;
}

}  // namespace

DeconvGeom deconv_geom(const ConvTranspose2dShape& s) {
  return {s.n, s.c_in, s.h, s.w, s.c_out, s.k, s.k, s.stride, s.stride, s.pad, s.pad};
}

DeconvGeom deconv_geom(const ConvTranspose1dShape& s) {
  return {s.n, s.c_in, 1, s.w, s.c_out, 1, s.k, 1, s.stride, 0, s.pad};
}

void deconv_validate(const DeconvGeom& d, const char* what) {
  const bool ok = d.n > 0 && d.c_in > 0 && d.h > 0 && d.w > 0 && d.c_out > 0 && d.ky > 0 && d.kx > 0 && d.sy > 0 &&
                  d.sx > 0 && d.py >= 0 && d.px >= 0 && d.py < d.ky && d.px < d.kx && d.out_h() > 0 && d.out_w() > 0;
  if (!ok)
    throw Error(Status::bad_argument,
                std::string(what) + ": transposed convolution c_in=" + std::to_string(d.c_in) + " " +
                    std::to_string(d.h) + "x" + std::to_string(d.w) + " c_out=" + std::to_string(d.c_out) +
                    " k=" + std::to_string(d.ky) + "x" + std::to_string(d.kx) + " stride=" + std::to_string(d.sy) +
                    "," + std::to_string(d.sx) + " pad=" + std::to_string(d.py) + "," + std::to_string(d.px) +
                    " is not valid (sizes > 0, 0 <= pad < kernel, a non-empty output)");
}

int deconv_phase_count(const DeconvGeom& d) { return d.sy * d.sx; }

GemmConvGeom deconv_phase_geom(const DeconvGeom& d, int phase) {
  const int a = phase / d.sx, b = phase % d.sx;
  const AxisPhase y = axis_phase(d.h, d.ky, d.sy, d.py, a), x = axis_phase(d.w, d.kx, d.sx, d.px, b);
  GemmConvGeom g;
  g.n = d.n; g.c_in = d.c_in; g.h = d.h; g.w = d.w; g.c_out = d.c_out;
  g.kh = y.taps; g.kw = x.taps; g.stride = 1; g.pad_y = y.pad; g.pad_x = x.pad;
  g.out_h = y.outs; g.out_w = x.outs;
  g.dst_row = d.out_w();
  g.dst_ch = int64_t(d.out_h()) * d.out_w();
  g.dst_img = g.dst_ch * d.c_out;
  g.y_step = d.sy; g.y_off = a; g.x_step = d.sx; g.x_off = b;
  return g;
}

double deconv_phase_macs(const DeconvGeom& d) {
  double macs = 0;
  for (int ph = 0; ph < deconv_phase_count(d); ++ph) macs += double(deconv_phase_geom(d, ph).macs());
  return macs;
}

size_t deconv_packed_floats(const DeconvGeom& d) {
  size_t total = 0;
  for (int ph = 0; ph < deconv_phase_count(d); ++ph) total += gemm_packed_floats(d.c_out, deconv_phase_geom(d, ph).k());
  return total;
}

void deconv_pack(const DeconvGeom& d, const float* w, float* packed) {
  for (int ph = 0; ph < deconv_phase_count(d); ++ph) {
    const int a = ph / d.sx, b = ph % d.sx;
    const AxisPhase y = axis_phase(d.h, d.ky, d.sy, d.py, a), x = axis_phase(d.w, d.kx, d.sx, d.px, b);
    const int64_t k = int64_t(d.c_in) * y.taps * x.taps;
    const int blocks = (d.c_out + kGemmMr - 1) / kGemmMr;
    for (int blk = 0; blk < blocks; ++blk)
      for (int ic = 0; ic < d.c_in; ++ic)
        for (int ty = 0; ty < y.taps; ++ty)
          for (int tx = 0; tx < x.taps; ++tx) {
            const int ky = y.r + (y.taps - 1 - ty) * d.sy, kx = x.r + (x.taps - 1 - tx) * d.sx;
            const int64_t kk = (int64_t(ic) * y.taps + ty) * x.taps + tx;
            for (int r = 0; r < kGemmMr; ++r) {
              const int oc = blk * kGemmMr + r;
              packed[(int64_t(blk) * k + kk) * kGemmMr + r] =
                  oc < d.c_out ? w[((int64_t(ic) * d.c_out + oc) * d.ky + ky) * d.kx + kx] : 0.f;
            }
          }
    packed += gemm_packed_floats(d.c_out, k);
  }
}

size_t deconv_scratch_floats(const DeconvGeom& d) {
  size_t most = 0;  // the B buffer follows each phase's K, so take the largest
  for (int ph = 0; ph < deconv_phase_count(d); ++ph) most = std::max(most, gemm_scratch_floats(deconv_phase_geom(d, ph)));
  return most;
}

void deconv_f32_phases(Isa isa, const DeconvGeom& d, const float* src, const float* packed, const float* bias,
                       float* dst, Activation act, const ThreadSplit& t, float* scratch) {
  // Bands of phase rows, every phase per band: the phases write interleaved pixels of the same
  // output lines, so a band's output (~512 KiB) is still in L2 when the next phase adds its
  // pixels, where whole-plane phases sent each line to L3 / DRAM once per phase (D1.5: 2 MB per
  // image). A band is the phase's GEMM on rows [r0, r0 + band): the input row offset moves into
  // the (signed) pad, the output row into y_off. Each output is summed exactly as before.
  const int phases = deconv_phase_count(d);
  int rows = 0;
  for (int ph = 0; ph < phases; ++ph) rows = std::max(rows, deconv_phase_geom(d, ph).out_h);
  const int64_t row_bytes = int64_t(d.sy) * d.out_w() * d.c_out * int64_t(sizeof(float)) * d.n;
  const int band = int(std::clamp<int64_t>(kDeconvBandBytes / std::max<int64_t>(row_bytes, 1), 1, std::max(rows, 1)));
  for (int r0 = 0; r0 < rows; r0 += band) {
    const float* pk = packed;
    for (int ph = 0; ph < phases; ++ph) {
      GemmConvGeom g = deconv_phase_geom(d, ph);
      const int64_t floats = gemm_packed_floats(d.c_out, g.k());
      if (g.out_h > r0 && g.out_w > 0) {
        g.out_h = std::min(band, g.out_h - r0);
        g.pad_y -= r0 * g.stride;
        g.y_off += r0 * g.y_step;
        gemm_conv_f32(isa, g, {src, pk, bias, nullptr, dst, act}, t, scratch);
      }
      pk += floats;
    }
  }
}

}  // namespace m2d

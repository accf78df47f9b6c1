// The beat activation network; see beat_net.h and docs/beats.md.
#include "audio/beat_net.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {
#include "audio/beat_net_weights.inc"

constexpr int kFeatures = 2 * kBeatNetBands;
constexpr int kC = kBeatNetChannels;
constexpr int kTaps = 3;  // every convolution but the 1x1 ones
constexpr double kTopDb = 80.0;
constexpr double kFloorPower = 1e-10;
static_assert(kBeatNetMels % kBeatNetBands == 0, "pooled bands must tile the mel bands");
static_assert(sizeof(kBeatNetInW) / sizeof(float) == static_cast<size_t>(kC) * kFeatures * kTaps, "input layer shape");
static_assert(sizeof(kBeatNetDilW) / sizeof(float) == static_cast<size_t>(kBeatNetBlocks) * kC * kC * kTaps, "block shape");
static_assert(sizeof(kBeatNetMixW) / sizeof(float) == static_cast<size_t>(kBeatNetBlocks) * kC * kC, "mix shape");
static_assert(sizeof(kBeatNetHeadW) / sizeof(float) == static_cast<size_t>(2) * kC, "head shape");

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// out [T, out_ch] = conv1d(in [T, in_ch]) with torch's weight layout [out, in, taps], zero
// padding `dilation` frames at each end (3 taps centred on the frame), plus bias.
RowMatrix conv(const RowMatrix& in, const float* weight, const float* bias, int out_ch, int taps, int dilation) {
  const int64_t T = in.rows();
  const int in_ch = static_cast<int>(in.cols());
  RowMatrix out(T, out_ch);
  out.rowwise() = Eigen::Map<const Eigen::RowVectorXf>(bias, out_ch);
  RowMatrix w(in_ch, out_ch);  // one tap's weights, transposed
  for (int k = 0; k < taps; ++k) {
    for (int o = 0; o < out_ch; ++o)
      for (int i = 0; i < in_ch; ++i) w(i, o) = weight[(static_cast<size_t>(o) * in_ch + i) * taps + k];
    const int64_t shift = static_cast<int64_t>(k - taps / 2) * dilation;  // frame t reads t + shift
    const int64_t lo = std::max<int64_t>(0, -shift), hi = std::min<int64_t>(T, T - shift);
    if (hi <= lo) continue;
    out.middleRows(lo, hi - lo).noalias() += in.middleRows(lo + shift, hi - lo) * w;
  }
  return out;
}

float sigmoid(float x) { return 1.f / (1.f + std::exp(-x)); }

}  // namespace

std::vector<float> beat_net_features(const Matrix& mel) {
  if (mel.rows != kBeatNetMels)
    throw Error(Status::bad_argument, "beat network: the mel spectrogram has " + std::to_string(mel.rows) +
                                          " bands, the network reads " + std::to_string(kBeatNetMels));
  const int64_t T = mel.cols;
  const int per_band = kBeatNetMels / kBeatNetBands;
  // Pooled dB levels [bands, T], floored kTopDb below the loudest.
  std::vector<double> pooled(static_cast<size_t>(kBeatNetBands * T), 0.0);
  double top = -1e300;
  for (int b = 0; b < kBeatNetBands; ++b)
    for (int64_t t = 0; t < T; ++t) {
      double s = 0;
      for (int m = b * per_band; m < (b + 1) * per_band; ++m)
        s += 10.0 * std::log10(std::max(static_cast<double>(mel.at(m, t)), kFloorPower));
      const double v = s / per_band;
      pooled[static_cast<size_t>(b * T + t)] = v;
      top = std::max(top, v);
    }
  for (double& v : pooled) v = std::max(v, top - kTopDb);
  std::vector<double> flux(pooled.size(), 0.0);
  double mean_flux = 0;
  for (int b = 0; b < kBeatNetBands; ++b)
    for (int64_t t = 1; t < T; ++t) {
      const size_t i = static_cast<size_t>(b * T + t);
      flux[i] = std::max(0.0, pooled[i] - pooled[i - 1]);
      mean_flux += flux[i];
    }
  mean_flux = T > 0 ? mean_flux / (static_cast<double>(kBeatNetBands) * T) : 0.0;
  std::vector<float> out(static_cast<size_t>(T * kFeatures));
  for (int64_t t = 0; t < T; ++t)
    for (int b = 0; b < kBeatNetBands; ++b) {
      const size_t i = static_cast<size_t>(b * T + t);
      out[static_cast<size_t>(t * kFeatures + b)] = static_cast<float>(flux[i] / (mean_flux + 1e-6));
      out[static_cast<size_t>(t * kFeatures + kBeatNetBands + b)] = static_cast<float>((pooled[i] - top) / kTopDb + 1.0);
    }
  return out;
}

BeatActivation beat_activation(const Matrix& mel) {
  const std::vector<float> feat = beat_net_features(mel);
  const int64_t T = mel.cols;
  BeatActivation out;
  if (T == 0) return out;
  const RowMatrix x = Eigen::Map<const RowMatrix>(feat.data(), T, kFeatures);
  RowMatrix h = conv(x, kBeatNetInW, kBeatNetInB, kC, kTaps, 1).cwiseMax(0.f);
  for (int b = 0; b < kBeatNetBlocks; ++b) {
    const RowMatrix d = conv(h, kBeatNetDilW + static_cast<size_t>(b) * kC * kC * kTaps, kBeatNetDilB + b * kC, kC, kTaps,
                             kBeatNetDilations[b]).cwiseMax(0.f);
    h += conv(d, kBeatNetMixW + static_cast<size_t>(b) * kC * kC, kBeatNetMixB + b * kC, kC, 1, 1);
  }
  const RowMatrix logits = conv(h, kBeatNetHeadW, kBeatNetHeadB, 2, 1, 1);
  out.beat.resize(static_cast<size_t>(T));
  out.downbeat.resize(static_cast<size_t>(T));
  for (int64_t t = 0; t < T; ++t) {
    out.beat[static_cast<size_t>(t)] = sigmoid(logits(t, 0));
    out.downbeat[static_cast<size_t>(t)] = sigmoid(logits(t, 1));
  }
  return out;
}

}  // namespace m2d

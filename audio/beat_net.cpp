// The beat activation network; see beat_net.h and docs/beats.md.
#include "audio/beat_net.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

// The ensemble's members: networks of one recipe trained with different seeds, each file written
// by tools/beat_net/train_beat_net.py in its own namespace. The activation is their mean
// (docs/beats.md: averaging seeds takes out what one seed's training got wrong by chance).
namespace member0 {
#include "audio/beat_net_member_0.inc"
}
namespace member1 {
#include "audio/beat_net_member_1.inc"
}
namespace member2 {
#include "audio/beat_net_member_2.inc"
}

constexpr int kBands = member0::kBeatNetBands;  // pooled mel bands, as every member reads them
constexpr int kFeatures = 2 * kBands;
constexpr int kTaps = 3;  // every convolution but the 1x1 ones
constexpr double kTopDb = 80.0;
constexpr double kFloorPower = 1e-10;

struct NetWeights {
  int channels, blocks;
  const int* dilations;
  const float *in_w, *in_b, *dil_w, *dil_b, *mix_w, *mix_b, *head_w, *head_b;
};

// One member's weights, its shapes checked against its own constants at compile time.
template <int Bands, int C, int Blocks, size_t NIn, size_t NDil, size_t NMix, size_t NHead>
constexpr NetWeights member(const int (&dilations)[Blocks], const float (&in_w)[NIn], const float* in_b,
                            const float (&dil_w)[NDil], const float* dil_b, const float (&mix_w)[NMix],
                            const float* mix_b, const float (&head_w)[NHead], const float* head_b) {
  static_assert(2 * Bands == kFeatures, "every member reads the same pooled features");
  static_assert(NIn == static_cast<size_t>(C) * kFeatures * kTaps, "input layer shape");
  static_assert(NDil == static_cast<size_t>(Blocks) * C * C * kTaps, "block shape");
  static_assert(NMix == static_cast<size_t>(Blocks) * C * C, "mix shape");
  static_assert(NHead == static_cast<size_t>(2) * C, "head shape");
  return NetWeights{C, Blocks, dilations, in_w, in_b, dil_w, dil_b, mix_w, mix_b, head_w, head_b};
}

#define M2D_BEAT_NET_MEMBER(ns)                                                                                   \
  member<ns::kBeatNetBands, ns::kBeatNetChannels>(ns::kBeatNetDilations, ns::kBeatNetInW, ns::kBeatNetInB,        \
                                                  ns::kBeatNetDilW, ns::kBeatNetDilB, ns::kBeatNetMixW,           \
                                                  ns::kBeatNetMixB, ns::kBeatNetHeadW, ns::kBeatNetHeadB)
constexpr NetWeights kMembers[] = {M2D_BEAT_NET_MEMBER(member0), M2D_BEAT_NET_MEMBER(member1),
                                   M2D_BEAT_NET_MEMBER(member2)};
#undef M2D_BEAT_NET_MEMBER
static_assert(kBeatNetMels % kBands == 0, "pooled bands must tile the mel bands");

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
  const int per_band = kBeatNetMels / kBands;
  // Pooled dB levels [bands, T], floored kTopDb below the loudest.
  std::vector<double> pooled(static_cast<size_t>(kBands * T), 0.0);
  double top = -1e300;
  for (int b = 0; b < kBands; ++b)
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
  for (int b = 0; b < kBands; ++b)
    for (int64_t t = 1; t < T; ++t) {
      const size_t i = static_cast<size_t>(b * T + t);
      flux[i] = std::max(0.0, pooled[i] - pooled[i - 1]);
      mean_flux += flux[i];
    }
  mean_flux = T > 0 ? mean_flux / (static_cast<double>(kBands) * T) : 0.0;
  std::vector<float> out(static_cast<size_t>(T * kFeatures));
  for (int64_t t = 0; t < T; ++t)
    for (int b = 0; b < kBands; ++b) {
      const size_t i = static_cast<size_t>(b * T + t);
      out[static_cast<size_t>(t * kFeatures + b)] = static_cast<float>(flux[i] / (mean_flux + 1e-6));
      out[static_cast<size_t>(t * kFeatures + kBands + b)] = static_cast<float>((pooled[i] - top) / kTopDb + 1.0);
    }
  return out;
}

BeatActivation beat_activation(const Matrix& mel, int threads) {
  const std::vector<float> feat = beat_net_features(mel);
  const int64_t T = mel.cols;
  BeatActivation out;
  if (T == 0) return out;
  const RowMatrix x = Eigen::Map<const RowMatrix>(feat.data(), T, kFeatures);
  constexpr int kMemberCount = static_cast<int>(std::size(kMembers));
  // Each member's logits on a thread of its own; summed below in member order, so the mean does
  // not depend on the thread count.
  std::vector<RowMatrix> logits(kMemberCount);
#pragma omp parallel for schedule(static, 1) num_threads(std::clamp(threads, 1, kMemberCount))
  for (int m = 0; m < kMemberCount; ++m) {
    const NetWeights& n = kMembers[m];
    const int C = n.channels;
    RowMatrix h = conv(x, n.in_w, n.in_b, C, kTaps, 1).cwiseMax(0.f);
    for (int b = 0; b < n.blocks; ++b) {
      const RowMatrix d = conv(h, n.dil_w + static_cast<size_t>(b) * C * C * kTaps, n.dil_b + b * C, C, kTaps,
                               n.dilations[b]).cwiseMax(0.f);
      h += conv(d, n.mix_w + static_cast<size_t>(b) * C * C, n.mix_b + b * C, C, 1, 1);
    }
    logits[static_cast<size_t>(m)] = conv(h, n.head_w, n.head_b, 2, 1, 1);
  }
  out.beat.assign(static_cast<size_t>(T), 0.f);
  out.downbeat.assign(static_cast<size_t>(T), 0.f);
  for (const RowMatrix& l : logits)
    for (int64_t t = 0; t < T; ++t) {
      out.beat[static_cast<size_t>(t)] += sigmoid(l(t, 0)) / kMemberCount;
      out.downbeat[static_cast<size_t>(t)] += sigmoid(l(t, 1)) / kMemberCount;
    }
  return out;
}

}  // namespace m2d

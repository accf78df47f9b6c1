#include "nets/decoders.h"

#include <algorithm>

namespace m2d {

namespace {

int64_t round16(int64_t floats) { return (floats + 15) / 16 * 16; }

struct MelGeometry {
  int k, stride, pad;
};
// SPEC §2, D1's (k, stride, pad); channel widths are embed * {1,1,1/2,1/2,1/4,1/4,1/8}, then 1.
constexpr MelGeometry kMelGeometry[8] = {{4, 1, 0}, {4, 2, 1}, {4, 2, 1}, {4, 2, 1},
                                         {3, 1, 1}, {4, 2, 1}, {3, 1, 1}, {4, 2, 1}};
constexpr int kMelDivisor[8] = {1, 1, 2, 2, 4, 4, 8, 0};  // 0: the 1-channel image
constexpr int kSeqLayers = 5;                               // embed * {1, 1/2, 1/4, 1/8, 1/16}

}  // namespace

MelDecoder::MelDecoder(const ArchConfig& arch, const TensorSource& read) {
  int c_in = arch.embed_dim, h = 1, w = 1;
  for (int j = 0; j < 8; ++j) {
    const bool last = (j == 7);
    const int c_out = last ? 1 : arch.embed_dim / kMelDivisor[j];
    const MelGeometry& g = kMelGeometry[j];
    const std::string name = "decoder_mel.deconvs." + std::to_string(j);
    layers_.push_back(load_conv_transpose2d(read, name, ConvTranspose2dShape{0, c_in, h, w, c_out, g.k, g.stride, g.pad},
                                            last, last ? "" : "decoder_mel.bns." + std::to_string(j),
                                            last ? Activation::none : Activation::relu));
    act_floats_ = std::max(act_floats_, layers_.back().out_floats());
    c_in = c_out;
    h = layers_.back().shape.out_h();
    w = layers_.back().shape.out_w();
  }
  act_floats_ = round16(act_floats_);
}

void MelDecoder::run(int n, const float* u, float* dst, float* ws, const ExecContext* ctx) const {
  float* ping = ws;
  float* pong = ws + n * act_floats_;
  const float* src = u;  // [n][E] is [n][E][1][1]
  for (size_t j = 0; j < layers_.size(); ++j) {
    float* out = (j + 1 == layers_.size()) ? dst : ping;
    layers_[j].run(n, src, out, ctx);
    src = out;
    std::swap(ping, pong);
  }
}

SeqDecoder::SeqDecoder(const ArchConfig& arch, int steps, const std::string& prefix, Activation final_act,
                       const TensorSource& read) {
  int c_in = arch.embed_dim, w = steps;
  for (int j = 0; j < kSeqLayers; ++j) {
    const int c_out = arch.embed_dim >> j;
    layers_.push_back(load_conv_transpose1d(read, prefix + ".deconvs." + std::to_string(j),
                                            ConvTranspose1dShape{0, c_in, w, c_out, 2, 2, 0}, Activation::relu));
    act_floats_ = std::max(act_floats_, layers_.back().out_floats());
    c_in = c_out;
    w = layers_.back().shape.out_w();
  }
  out_ = load_conv1d(read, prefix + ".out", Conv1dShape{0, c_in, w, 1, 1, 1, 0}, final_act);
  act_floats_ = round16(act_floats_);
}

void SeqDecoder::run(int n, const float* ft, float* dst, float* ws, const ExecContext* ctx) const {
  float* ping = ws;
  float* pong = ws + n * act_floats_;
  const float* src = ft;
  for (const ConvTranspose1dLayer& l : layers_) {
    l.run(n, src, ping, ctx);
    src = ping;
    std::swap(ping, pong);
  }
  out_.run(n, src, dst, ctx);
}

}  // namespace m2d

// D1 (mel), D2 (melody), D3 (rhythm) of SPEC §2, built from the architecture's sizes with BN
// folded at load. Immutable after construction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nets/exec.h"
#include "nets/layers.h"
#include "nets/model_config.h"

namespace m2d {

// D1: u as [n][E][1][1] -> ConvTranspose2d x 8 -> [n][1][128][128] (no final activation).
class MelDecoder {
 public:
  MelDecoder(const ArchConfig& arch, const TensorSource& read);
  int out_h() const { return layers_.back().shape.out_h(); }
  int out_w() const { return layers_.back().shape.out_w(); }
  int64_t workspace_floats() const { return 2 * act_floats_; }  // per sample
  // u [n][E] -> dst [n][1][out_h][out_w]; ws: n * workspace_floats(). Threads: none.
  void run(int n, const float* u, float* dst, float* ws, const ExecContext* ctx = nullptr) const;
  size_t scratch_floats() const;  // per thread, fast backend (nets/fast_plan.cpp)

 private:
  std::vector<ConvTranspose2dLayer> layers_;
  int64_t act_floats_ = 0;
};

// D2 / D3: ft [n][E][steps] -> ConvTranspose1d (k 2, s 2) x 5 + ReLU -> Conv1d 1x1 -> [n][1][steps*32];
// `prefix` is "decoder_melody" (no final activation) or "decoder_rhythm" (sigmoid).
class SeqDecoder {
 public:
  SeqDecoder(const ArchConfig& arch, int steps, const std::string& prefix, Activation final_act,
             const TensorSource& read);
  int out_w() const { return out_.shape.out_w(); }
  int64_t workspace_floats() const { return 2 * act_floats_; }
  void run(int n, const float* ft, float* dst, float* ws, const ExecContext* ctx = nullptr) const;
  size_t scratch_floats() const;  // per thread, fast backend (nets/fast_plan.cpp)

 private:
  std::vector<ConvTranspose1dLayer> layers_;
  Conv1dLayer out_;
  int64_t act_floats_ = 0;
};

}  // namespace m2d

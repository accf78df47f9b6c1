// E (SPEC §2): ResNet-50 "v1.5" trunk, conv_6 (1x1, bias), the width mean and the step mean.
// Built from the architecture's sizes; BN folded at load. Immutable after construction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nets/exec.h"
#include "nets/layers.h"
#include "nets/model_config.h"

namespace m2d {

class Encoder {
 public:
  Encoder(const ArchConfig& arch, const TensorSource& read);

  int embed_dim() const { return conv6_.shape.c_out; }
  int steps() const { return conv6_.shape.out_h(); }  // f_t's time steps: input_frames / 32
  // Scratch floats per sample; run() takes n times this (any n).
  int64_t workspace_floats() const { return 2 * io_floats_ + mid_floats_ + inner_floats_; }
  // x [n][1][input_frames][input_bands] -> ft [n][E][steps], u [n][E].
  // ws: n * workspace_floats() floats, 64-byte aligned. Threads: none.
  void run(int n, const float* x, float* ft, float* u, float* ws, const ExecContext* ctx = nullptr) const;
  size_t scratch_floats() const;  // per thread, fast backend (nets/fast_plan.cpp)
  // The names of the layers that run bf16 (bf16 panels packed: a model loaded for bf16 on a CPU
  // that runs it), in graph order; the others run fp32 (docs/precision.md, "Which layers").
  std::vector<std::string> bf16_layer_names() const;
  size_t widen_floats(size_t budget) const;  // 16-bit weight scratch per run (0: none; Conv2dLayer)

 private:
  void run_layers(int n, const float* x, float* ft, float* u, float* ws, const ExecContext* ctx) const;
  struct Bottleneck {
    Conv2dLayer conv1, conv2, conv3;  // conv3 adds the shortcut, then ReLU
    bool has_downsample = false;
    Conv2dLayer downsample;
  };
  Conv2dLayer stem_;        // conv1 7x7/2 + bn1 + ReLU
  Maxpool2dLayer pool_;     // 3x3/2 pad 1
  std::vector<Bottleneck> blocks_;
  Conv2dLayer conv6_;
  MeanLayer width_mean_;    // [E][T'][F'] -> f_t [E][T']
  MeanLayer step_mean_;     // f_t [E][T'] -> u [E]
  // run()'s activation slots, per sample, rounded to 16 floats and skewed (encoder.cpp).
  int64_t io_floats_ = 0, mid_floats_ = 0, inner_floats_ = 0;
};

}  // namespace m2d

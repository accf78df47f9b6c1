// P (SPEC §2): Linear E->E, resatt_blocks x Res-Att, Linear E->K (logits). BN folded at load.
#pragma once

#include <cstdint>
#include <vector>

#include "nets/exec.h"
#include "nets/layers.h"
#include "nets/model_config.h"

namespace m2d {

class Predictor {
 public:
  Predictor(const ArchConfig& arch, const TensorSource& read);
  int num_classes() const { return output_.shape.out; }
  int64_t workspace_floats() const { return 4 * width_; }  // per sample
  size_t widen_floats() const;
  size_t scratch_floats() const;  // per thread, fast backend (bf16 layers' engine scratch; 0 for fp32)  // the largest 16-bit layer's weights, per run (0: none)
  // u [n][E] -> logits [n][K]; ws: n * workspace_floats(). Threads: none of its own; inside an
  // exec_team region (ctx->in_team) every thread of the team calls it.
  void run(int n, const float* u, float* logits, float* ws, const ExecContext* ctx = nullptr) const;

 private:
  struct ResAtt {
    LinearLayer fc1, fc2;         // + bn1 / bn2 folded, ReLU each
    LinearLayer se_down, se_up;   // ReLU, sigmoid
  };
  LinearLayer input_;
  std::vector<ResAtt> blocks_;
  LinearLayer output_;
  bool shortcut_ = true;
  int64_t width_ = 0;  // the widest vector of a block, rounded to 16
};

}  // namespace m2d

#include "nets/predictor.h"

#include <algorithm>
#include <string>

#include "kernels/eltwise/eltwise.h"
#include "kernels/gate/gate.h"

namespace m2d {

Predictor::Predictor(const ArchConfig& arch, const TensorSource& read) {
  const int e = arch.embed_dim, hid = arch.predictor_hidden, se = arch.se_width;
  input_ = load_linear(read, "predictor.input", LinearShape{0, e, e}, "", Activation::none);
  for (int r = 0; r < arch.resatt_blocks; ++r) {
    const std::string p = "predictor.blocks." + std::to_string(r) + ".";
    ResAtt blk;
    blk.fc1 = load_linear(read, p + "fc1", LinearShape{0, e, hid}, p + "bn1", Activation::relu);
    blk.fc2 = load_linear(read, p + "fc2", LinearShape{0, hid, e}, p + "bn2", Activation::relu);
    blk.se_down = load_linear(read, p + "se_down", LinearShape{0, e, se}, "", Activation::relu);
    blk.se_up = load_linear(read, p + "se_up", LinearShape{0, se, e}, "", Activation::sigmoid);
    blocks_.push_back(std::move(blk));
  }
  output_ = load_linear(read, "predictor.output", LinearShape{0, e, arch.num_classes}, "", Activation::none);
  shortcut_ = arch.resatt_shortcut;
  width_ = (std::max({e, hid, se}) + 15) / 16 * 16;
}

size_t Predictor::widen_floats() const {
  size_t most = std::max(input_.widen_floats(), output_.widen_floats());
  for (const ResAtt& b : blocks_)
    most = std::max({most, b.fc1.widen_floats(), b.fc2.widen_floats(), b.se_down.widen_floats(), b.se_up.widen_floats()});
  return most;
}

void Predictor::run(int n, const float* u, float* logits, float* ws, const ExecContext* ctx) const {
  const int64_t slot = n * width_;
  float* x = ws;              // [n][E], the residual stream
  float* hidden = ws + slot;  // [n][H]
  float* h = ws + 2 * slot;   // [n][E]
  float* gate = ws + 3 * slot;
  float* squeezed = hidden;   // [n][S]: hidden is free once h is computed
  // The SE linears (E x S and S x E, S = 16) and the gate are too small for a parallel region of
  // their own: outside a team the fast backend runs them on the calling thread (docs/decisions/
  // 002-conv-engine.md). Inside exec_team's region (Model::run_chunk) every thread runs
  // this code: they split like the other layers, a team barrier (~0.4 us) after each.
  const bool team = ctx && ctx->in_team;
  ExecContext one;
  if (ctx) one = *ctx, one.threads = 1;
  const ExecContext* small = team ? ctx : ctx ? &one : nullptr;
  const int64_t count = int64_t(n) * input_.shape.out;
  input_.run(n, u, nullptr, x, ctx);
  for (const ResAtt& blk : blocks_) {
    blk.fc1.run(n, x, nullptr, hidden, ctx);
    blk.fc2.run(n, hidden, nullptr, h, ctx);
    blk.se_down.run(n, h, nullptr, squeezed, small);
    blk.se_up.run(n, squeezed, nullptr, gate, small);
    const float* shortcut = shortcut_ ? x : nullptr;
    if (team) exec_parallel(*ctx, [&](const ThreadSplit& t, float*) { gate_f32(ctx->isa, count, shortcut, h, gate, x, t); });
    else if (ctx) gate_f32(ctx->isa, count, shortcut, h, gate, x);
    else gate_f32_ref(count, shortcut, h, gate, x);
  }
  output_.run(n, x, nullptr, logits, ctx);
}

}  // namespace m2d

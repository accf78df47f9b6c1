#include "nets/encoder.h"

#include <algorithm>
#include <string>

#include "common/error.h"

namespace m2d {

namespace {

int64_t round16(int64_t floats) { return (floats + 15) / 16 * 16; }

// The slots' sizes are multiples of 4 KiB on the paper shapes (a stage-0 tensor is 1 MiB), so
// without a skew the same element of cur, next, t1 and t2 falls in the same L1 and L2 set, and a
// bottleneck's conv3 (residual rows in, dst rows out, 8 channels each, 4 KiB apart at stage 0)
// thrashes one 12-way L1 set. Each slot gets a different odd number of extra cache lines:
// graph/EP/bs1 -2.6% (per layer: stage-0 conv3 -7 to -12%), alternating binaries.
constexpr int64_t kIoSkew = 5 * 16, kMidSkew = 11 * 16, kInnerSkew = 3 * 16;

}  // namespace

Encoder::Encoder(const ArchConfig& arch, const TensorSource& read) {
  const int b = arch.base_width;
  const int frames = arch.input_frames, bands = arch.input_bands;
  stem_ = load_conv2d(read, "encoder.conv1", Conv2dShape{0, 1, frames, bands, b, 7, 7, 2, 3}, false,
                      "encoder.bn1", Activation::relu);
  // Slot sizes (run()): io = the stem, the pool, every block output and projected shortcut;
  // mid = conv1 outputs and conv6's; inner = conv2 outputs.
  int64_t io = stem_.out_floats(), mid = 0, inner = 0;
  pool_.shape = Maxpool2dShape{0, b, stem_.shape.out_h(), stem_.shape.out_w(), 3, 2, 1};
  int h = pool_.shape.out_h(), w = pool_.shape.out_w(), c_in = b;
  io = std::max(io, int64_t(c_in) * h * w);
  // A bf16 model runs the 1x1 layers of the first bottleneck block in fp32: conv1 and the
  // projection read the stem's pooled output, conv3 adds to the projection. Rounding them made
  // a third of the logits' error, and bf16 then changed the top-1 of 1 phrase in 229 of the
  // corpus songs and one song's choreography; with them in fp32, none. The block's 3x3 layer
  // stays bf16 (its fp32 Winograd costs 2x; docs/precision.md, "Which layers run bf16").
  TensorSource read_fp32 = read;
  read_fp32.storage.precision = Precision::fp32;
  for (int s = 0; s < 4; ++s) {
    const int planes = b << s, c_out = planes * arch.expansion;
    for (int i = 0; i < arch.blocks[size_t(s)]; ++i) {
      const int stride = (s > 0 && i == 0) ? 2 : 1;
      const std::string p = "encoder.stages." + std::to_string(s) + "." + std::to_string(i) + ".";
      const TensorSource& src = (s == 0 && i == 0) ? read_fp32 : read;
      Bottleneck blk;
      blk.conv1 = load_conv2d(src, p + "conv1", Conv2dShape{0, c_in, h, w, planes, 1, 1, 1, 0}, false, p + "bn1",
                              Activation::relu);
      blk.conv2 = load_conv2d(read, p + "conv2", Conv2dShape{0, planes, h, w, planes, 3, 3, stride, 1}, false,
                              p + "bn2", Activation::relu);
      const int oh = blk.conv2.shape.out_h(), ow = blk.conv2.shape.out_w();
      blk.conv3 = load_conv2d(src, p + "conv3", Conv2dShape{0, planes, oh, ow, c_out, 1, 1, 1, 0}, false,
                              p + "bn3", Activation::relu);
      // docs/tensor_names.md: block 0 of every stage projects its shortcut.
      blk.has_downsample = (i == 0);
      if (blk.has_downsample)
        blk.downsample = load_conv2d(src, p + "downsample.0", Conv2dShape{0, c_in, h, w, c_out, 1, 1, stride, 0},
                                     false, p + "downsample.1", Activation::none);
      else if (c_in != c_out || stride != 1)
        throw Error(Status::internal, p + ": identity shortcut across a shape change");
      io = std::max(io, blk.conv3.out_floats());
      mid = std::max(mid, blk.conv1.out_floats());
      if (blk.has_downsample) io = std::max(io, blk.downsample.out_floats());
      inner = std::max(inner, blk.conv2.out_floats());
      blocks_.push_back(std::move(blk));
      c_in = c_out;
      h = oh;
      w = ow;
    }
  }
  conv6_ = load_conv2d(read, "encoder.conv6", Conv2dShape{0, c_in, h, w, arch.embed_dim, 1, 1, 1, 0}, true, "",
                       Activation::none);
  mid = std::max(mid, conv6_.out_floats());
  width_mean_ = MeanLayer{int64_t(arch.embed_dim) * conv6_.shape.out_h(), conv6_.shape.out_w()};
  step_mean_ = MeanLayer{arch.embed_dim, conv6_.shape.out_h()};
  io_floats_ = round16(io) + kIoSkew;
  mid_floats_ = round16(mid) + kMidSkew;
  inner_floats_ = round16(inner) + kInnerSkew;
}

size_t Encoder::widen_floats(size_t budget) const {
  size_t most = std::max(stem_.widen_floats(budget), conv6_.widen_floats(budget));
  for (const Bottleneck& b : blocks_) {
    most = std::max({most, b.conv1.widen_floats(budget), b.conv2.widen_floats(budget), b.conv3.widen_floats(budget)});
    if (b.has_downsample) most = std::max(most, b.downsample.widen_floats(budget));
  }
  return most;
}

void Encoder::run(int n, const float* x, float* ft, float* u, float* ws, const ExecContext* ctx) const {
  // The fast backend's fp32 layers run in one team region (nets/exec.h exec_team); 16-bit weights
  // (their widening checks its scratch and may throw) and oneDNN open a region per layer.
  if (opens_team(ctx)) {
    exec_team(*ctx, [&](const ExecContext& team) { run_layers(n, x, ft, u, ws, &team); });
    return;
  }
  run_layers(n, x, ft, u, ws, ctx);
}

void Encoder::run_layers(int n, const float* x, float* ft, float* u, float* ws, const ExecContext* ctx) const {
  // Four buffers of n activations each, each sized for what it holds: the block input and
  // output ping-pong (io; the stem writes into `next` before the pool), t1 (conv1's output)
  // and t2 (conv2's output). A projecting block writes its shortcut into `next` first and its
  // output over its own input (free once conv1 and the projection have read it).
  float* cur = ws;
  float* next = cur + n * io_floats_;
  float* t1 = next + n * io_floats_;
  float* t2 = t1 + n * mid_floats_;

  // The fast backend pools the stem's rows as it computes them (Conv2dLayer::run_fast_with_maxpool).
  if (!ctx || !stem_.run_fast_with_maxpool(n, x, pool_.shape, cur, *ctx)) {
    stem_.run(n, x, nullptr, next, ctx);
    pool_.run(n, next, cur, ctx);
  }
  for (const Bottleneck& blk : blocks_) {
    if (blk.has_downsample) blk.downsample.run(n, cur, nullptr, next, ctx);
    blk.conv1.run(n, cur, nullptr, t1, ctx);
    blk.conv2.run(n, t1, nullptr, t2, ctx);
    if (blk.has_downsample) {
      blk.conv3.run(n, t2, next, cur, ctx);  // residual: the shortcut in next; output over the input
    } else {
      blk.conv3.run(n, t2, cur, next, ctx);
      std::swap(cur, next);
    }
  }
  conv6_.run(n, cur, nullptr, t1, ctx);
  width_mean_.run(n, t1, ft, ctx);
  step_mean_.run(n, ft, u, ctx);
}

}  // namespace m2d

#include "nets/encoder.h"

#include <algorithm>
#include <string>

#include "common/error.h"

namespace m2d {

namespace {

int64_t round16(int64_t floats) { return (floats + 15) / 16 * 16; }

}  // namespace

Encoder::Encoder(const ArchConfig& arch, const TensorReader& read) {
  const int b = arch.base_width;
  const int frames = arch.input_frames, bands = arch.input_bands;
  stem_ = load_conv2d(read, "encoder.conv1", Conv2dShape{0, 1, frames, bands, b, 7, 7, 2, 3}, false,
                      "encoder.bn1", Activation::relu);
  int64_t largest = stem_.out_floats();
  pool_.shape = Maxpool2dShape{0, b, stem_.shape.out_h(), stem_.shape.out_w(), 3, 2, 1};
  int h = pool_.shape.out_h(), w = pool_.shape.out_w(), c_in = b;
  largest = std::max(largest, int64_t(c_in) * h * w);
  for (int s = 0; s < 4; ++s) {
    const int planes = b << s, c_out = planes * arch.expansion;
    for (int i = 0; i < arch.blocks[size_t(s)]; ++i) {
      const int stride = (s > 0 && i == 0) ? 2 : 1;
      const std::string p = "encoder.stages." + std::to_string(s) + "." + std::to_string(i) + ".";
      Bottleneck blk;
      blk.conv1 = load_conv2d(read, p + "conv1", Conv2dShape{0, c_in, h, w, planes, 1, 1, 1, 0}, false, p + "bn1",
                              Activation::relu);
      blk.conv2 = load_conv2d(read, p + "conv2", Conv2dShape{0, planes, h, w, planes, 3, 3, stride, 1}, false,
                              p + "bn2", Activation::relu);
      const int oh = blk.conv2.shape.out_h(), ow = blk.conv2.shape.out_w();
      blk.conv3 = load_conv2d(read, p + "conv3", Conv2dShape{0, planes, oh, ow, c_out, 1, 1, 1, 0}, false,
                              p + "bn3", Activation::relu);
      // docs/tensor_names.md: block 0 of every stage projects its shortcut.
      blk.has_downsample = (i == 0);
      if (blk.has_downsample)
        blk.downsample = load_conv2d(read, p + "downsample.0", Conv2dShape{0, c_in, h, w, c_out, 1, 1, stride, 0},
                                     false, p + "downsample.1", Activation::none);
      else if (c_in != c_out || stride != 1)
        throw Error(Status::internal, p + ": identity shortcut across a shape change");
      largest = std::max({largest, blk.conv1.out_floats(), blk.conv2.out_floats(), blk.conv3.out_floats()});
      blocks_.push_back(std::move(blk));
      c_in = c_out;
      h = oh;
      w = ow;
    }
  }
  conv6_ = load_conv2d(read, "encoder.conv6", Conv2dShape{0, c_in, h, w, arch.embed_dim, 1, 1, 1, 0}, true, "",
                       Activation::none);
  largest = std::max(largest, conv6_.out_floats());
  width_mean_ = MeanLayer{int64_t(arch.embed_dim) * conv6_.shape.out_h(), conv6_.shape.out_w()};
  step_mean_ = MeanLayer{arch.embed_dim, conv6_.shape.out_h()};
  act_floats_ = round16(largest);
}

void Encoder::run(int n, const float* x, float* ft, float* u, float* ws, const ExecContext* ctx) const {
  // Five buffers of n activations each: the block input and output ping-pong, two inner
  // activations, and the projected shortcut.
  const int64_t slot = n * act_floats_;
  float* cur = ws;
  float* next = ws + slot;
  float* t1 = ws + 2 * slot;
  float* t2 = ws + 3 * slot;
  float* shortcut = ws + 4 * slot;

  stem_.run(n, x, nullptr, t1, ctx);
  pool_.run(n, t1, cur, ctx);
  for (const Bottleneck& blk : blocks_) {
    blk.conv1.run(n, cur, nullptr, t1, ctx);
    blk.conv2.run(n, t1, nullptr, t2, ctx);
    const float* res = cur;
    if (blk.has_downsample) {
      blk.downsample.run(n, cur, nullptr, shortcut, ctx);
      res = shortcut;
    }
    blk.conv3.run(n, t2, res, next, ctx);
    std::swap(cur, next);
  }
  conv6_.run(n, cur, nullptr, t1, ctx);
  width_mean_.run(n, t1, ft, ctx);
  step_mean_.run(n, ft, u, ctx);
}

}  // namespace m2d

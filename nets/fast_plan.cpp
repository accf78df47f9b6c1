// Scratch the fast backend needs per thread, per network: the largest of its layers'.
#include <algorithm>
#include <string>
#include <vector>

#include "nets/decoders.h"
#include "nets/encoder.h"

namespace m2d {

size_t Encoder::scratch_floats() const {
  size_t most = std::max(stem_.scratch_floats(), conv6_.scratch_floats());
  for (const Bottleneck& b : blocks_) {
    most = std::max({most, b.conv1.scratch_floats(), b.conv2.scratch_floats(), b.conv3.scratch_floats()});
    if (b.has_downsample) most = std::max(most, b.downsample.scratch_floats());
  }
  return most;
}

std::vector<std::string> Encoder::bf16_layer_names() const {
  std::vector<std::string> names;
  const auto add = [&](const Conv2dLayer& l) {
    if (!l.packed_bf16.empty()) names.push_back(l.name);
  };
  add(stem_);
  for (const Bottleneck& b : blocks_) {
    add(b.conv1), add(b.conv2), add(b.conv3);
    if (b.has_downsample) add(b.downsample);
  }
  add(conv6_);
  return names;
}

size_t MelDecoder::scratch_floats() const {
  size_t most = 0;
  for (const ConvTranspose2dLayer& l : layers_) most = std::max(most, l.scratch_floats());
  return most;
}

size_t SeqDecoder::scratch_floats() const {
  size_t most = out_.scratch_floats();
  for (const ConvTranspose1dLayer& l : layers_) most = std::max(most, l.scratch_floats());
  return most;
}

}  // namespace m2d

#include "train/predictor_io.h"

#include "common/error.h"

namespace m2d {
namespace train {
namespace {

std::string shape_text(const std::vector<int64_t>& s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? "," : "") + std::to_string(s[i]);
  return t + "]";
}

}  // namespace

void load_predictor(const WeightFile& file, PredictorNet<float>& net) {
  auto load = [&](const NamedSlice& s, float* dst) {
    const TensorInfo* info = file.find(s.name);
    if (!info) throw Error(Status::bad_file, file.path() + ": tensor '" + s.name + "' is missing");
    if (info->shape != s.shape)
      throw Error(Status::bad_file, file.path() + ": tensor '" + s.name + "': shape " + shape_text(info->shape) +
                                        ", expected " + shape_text(s.shape) + " from m2d.arch.*");
    const std::vector<float> v = file.read_f32(s.name);
    std::copy(v.begin(), v.end(), dst);
  };
  for (const NamedSlice& s : net.param_slices()) load(s, net.params().data() + s.offset);
  for (const NamedSlice& s : net.buffer_slices()) load(s, net.buffers().data() + s.offset);
}

void write_with_predictor(const WeightFile& file, const PredictorNet<float>& net, const std::vector<float>& transition,
                          const std::string& out_path) {
  const int k = net.shape().classes;
  if (!transition.empty() && transition.size() != static_cast<size_t>(k) * k)
    throw Error(Status::internal, "write_with_predictor: transition has " + std::to_string(transition.size()) +
                                      " entries, expected K*K");
  WeightWriter writer(file.config());
  for (const TensorInfo& t : file.tensors()) {
    if (t.name.rfind("predictor.", 0) == 0) continue;
    if (t.name == "transition" && !transition.empty()) continue;
    const std::vector<float> v = file.read_f32(t.name);
    // fp16/bf16 values are exact in fp32, so the round trip stores the same bits.
    writer.add(t.name, t.shape, v.data(), t.dtype);
  }
  for (const NamedSlice& s : net.param_slices()) writer.add(s.name, s.shape, net.params().data() + s.offset);
  for (const NamedSlice& s : net.buffer_slices()) writer.add(s.name, s.shape, net.buffers().data() + s.offset);
  if (!transition.empty()) writer.add("transition", {k, k}, transition.data());
  writer.write(out_path);
}

}  // namespace train
}  // namespace m2d

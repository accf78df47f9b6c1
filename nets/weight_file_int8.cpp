// The int8 tensors of a weight file (weights_format.md, "int8 tensors"): the checks the reader
// (bad_file) and the writer (bad_argument) share, the reader's view, the writer's add_int8.
#include <cmath>
#include <cstring>
#include <map>

#include "common/error.h"
#include "nets/weight_file.h"
#include "nets/weight_file_format.h"

namespace m2d {
namespace m2dw {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

float f32_at(const uint8_t* bytes, int64_t i) {
  float v;
  std::memcpy(&v, bytes + 4 * i, 4);
  return v;
}

}  // namespace

std::string int8_companion_layer(const std::string& name) {
  for (const char* suffix : {kWeightScaleSuffix, kInputQuantSuffix})
    if (ends_with(name, suffix)) return name.substr(0, name.size() - std::strlen(suffix));
  return "";
}

void validate_int8(const std::vector<TensorBytes>& tensors, const std::string& where, Status status) {
  std::map<std::string, const TensorBytes*> by_name;
  for (const TensorBytes& t : tensors) by_name[*t.name] = &t;
  const auto fail = [&](const std::string& name, const std::string& what) {
    throw Error(status, where + ": tensor " + quoted(name) + ": " + what);
  };
  for (const TensorBytes& t : tensors) {
    const std::string& name = *t.name;
    const std::string layer = int8_companion_layer(name);
    if (!layer.empty()) {
      const auto w = by_name.find(layer + ".weight");
      if (w == by_name.end() || w->second->dtype != DType::i8)
        fail(name, "an int8 scale, but '" + layer + ".weight' is not stored as i8 (an inconsistent quantised file; "
                   "re-run m2d-convert quantize)");
      continue;
    }
    if (t.dtype != DType::i8) continue;
    const std::vector<int64_t>& shape = *t.shape;
    if (!ends_with(name, ".weight") || (shape.size() != 2 && shape.size() != 4) ||
        (name.rfind("encoder.", 0) != 0 && name.rfind("predictor.", 0) != 0))
      fail(name, "i8 is only for the encoder's and predictor's convolution and linear weights");
    int64_t numel = 1;
    for (int64_t d : shape) numel *= d;
    for (int64_t i = 0; i < numel; ++i)
      if (int8_t(t.bytes[i]) == -128)
        fail(name, "element " + std::to_string(i) + " is -128; int8 weights are symmetric, -127..127");
    const std::string base = name.substr(0, name.size() - std::strlen(".weight"));
    const auto scale = by_name.find(base + kWeightScaleSuffix);
    const auto quant = by_name.find(base + kInputQuantSuffix);
    if (scale == by_name.end() || quant == by_name.end())
      fail(name, "stored as i8 without '" + base + (scale == by_name.end() ? kWeightScaleSuffix : kInputQuantSuffix) +
                     "' (an inconsistent quantised file; re-run m2d-convert quantize)");
    const TensorBytes& s = *scale->second;
    if (s.dtype != DType::f32 || *s.shape != std::vector<int64_t>{shape[0]})
      fail(*s.name, std::string(dtype_name(s.dtype)) + " " + shape_string(*s.shape) + ", expected f32 [" +
                        std::to_string(shape[0]) + "] (one scale per output channel of '" + name + "')");
    for (int64_t c = 0; c < shape[0]; ++c) {
      const float v = f32_at(s.bytes, c);
      if (!(std::isfinite(v) && v > 0.f)) fail(*s.name, "scale " + std::to_string(c) + " = " + std::to_string(v) + " is not finite and > 0");
    }
    const TensorBytes& q = *quant->second;
    if (q.dtype != DType::f32 || *q.shape != std::vector<int64_t>{2})
      fail(*q.name, std::string(dtype_name(q.dtype)) + " " + shape_string(*q.shape) + ", expected f32 [2] (input scale, zero point)");
    const float in_scale = f32_at(q.bytes, 0), zp = f32_at(q.bytes, 1);
    if (!(std::isfinite(in_scale) && in_scale > 0.f))
      fail(*q.name, "input scale " + std::to_string(in_scale) + " is not finite and > 0");
    if (!(zp == 0.f || zp == 128.f)) fail(*q.name, "zero point " + std::to_string(zp) + " is not 0 or 128");
  }
}

}  // namespace m2dw

bool WeightFile::has_int8() const {
  for (const TensorInfo& t : tensors_)
    if (t.dtype == DType::i8) return true;
  return false;
}

bool WeightFile::int8_weight(const std::string& name, Int8Weight& out) const {
  const TensorInfo* t = find(name);
  if (!t || t->dtype != DType::i8) return false;
  const std::string base = name.substr(0, name.size() - std::strlen(".weight"));
  out.values = reinterpret_cast<const int8_t*>(map_ + data_offset_ + t->offset);
  out.scale = read_f32(base + kWeightScaleSuffix);  // validated at open
  const std::vector<float> q = read_f32(base + kInputQuantSuffix);
  out.input_scale = q[0];
  out.input_zero_point = int(q[1]);
  return true;
}

void WeightWriter::add_int8(const std::string& weight_name, const std::vector<int64_t>& shape, const int8_t* values,
                            const std::vector<float>& scale, float input_scale, int input_zero_point) {
  const std::string base = weight_name.size() > 7 ? weight_name.substr(0, weight_name.size() - 7) : weight_name;
  add_raw(weight_name, shape, DType::i8, values);
  add(base + kWeightScaleSuffix, {int64_t(scale.size())}, scale.data());
  const float q[2] = {input_scale, float(input_zero_point)};
  add(base + kInputQuantSuffix, {2}, q);
}

}  // namespace m2d

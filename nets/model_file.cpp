// Model from a weight file. Kept apart from model.cpp so that code building a Model from another
// tensor source (tests, converters) does not link the file reader.
#include <algorithm>
#include <cstdlib>
#include <memory>
#if defined(__linux__)
#include <malloc.h>  // malloc_trim (glibc)
#endif

#include "common/error.h"
#include "nets/model.h"
#include "nets/weight_file.h"

namespace m2d {

namespace {

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
  return s + "]";
}

// The fp32 copy of one layer's weights at a time, while the layers pack theirs: the loaders
// give the spent copy back (TensorSource::recycle) and the next large tensor is read into the
// same memory. Without it every layer's copy is a fresh mapping (above the 1 MiB mmap
// threshold) whose pages the kernel faults in and clears, then unmaps, once per layer.
struct SpentWeights {
  std::vector<float> buffer;
  size_t largest = 0;  // floats of the file's largest f32 tensor: the buffer's one size
};

// Tensors below this many floats (64 KiB) are read into their own vector (biases, BatchNorm
// statistics); every weight above it is packed and given back.
constexpr size_t kRecycledMinFloats = size_t(1) << 14;

// Reads a tensor as fp32, then gives the file's pages back: the model keeps its own copy.
TensorReader file_reader(const WeightFile& file, std::shared_ptr<SpentWeights> spent) {
  return [&file, spent](const std::string& name, const std::vector<int64_t>& shape) {
    const TensorInfo* info = file.find(name);
    if (!info) throw Error(Status::bad_file, file.path() + ": tensor '" + name + "' is missing");
    if (info->shape != shape)
      throw Error(Status::bad_file, file.path() + ": tensor '" + name + "': shape " + shape_text(info->shape) +
                                        ", expected " + shape_text(shape) + " from m2d.arch.*");
    const size_t n = size_t(info->numel());
    std::vector<float> values;
    if (spent && info->dtype == DType::f32 && n >= kRecycledMinFloats) {
      values = std::move(spent->buffer);
      if (values.capacity() < spent->largest) values.reserve(spent->largest);
      const float* f = file.f32_view(name);
      values.assign(f, f + n);  // into the kept capacity: one copy, no zero fill, no fresh pages
    } else {
      values = file.read_f32(name);
    }
    file.release(name);
    return values;
  };
}

TensorSource file_source(const WeightFile& file, const LoadOptions& options) {
  TensorSource src;
  std::shared_ptr<SpentWeights> spent;
  if (!options.storage.reference) {
    // Only when no layer keeps its fp32 copy: a kept copy would hold the largest tensor's capacity.
    spent = std::make_shared<SpentWeights>();
    for (const TensorInfo& t : file.tensors())
      if (t.dtype == DType::f32) spent->largest = std::max(spent->largest, size_t(t.numel()));
    src.recycle = [spent](std::vector<float>&& v) {
      if (v.capacity() >= spent->largest && spent->buffer.capacity() < spent->largest) spent->buffer = std::move(v);
    };
  }
  src.read = file_reader(file, spent);
  src.stored_half = [&file](const std::string& name, HalfType& type) {
    const TensorInfo* info = file.find(name);
    if (!info || (info->dtype != DType::f16 && info->dtype != DType::bf16)) return false;
    type = info->dtype == DType::f16 ? HalfType::f16 : HalfType::bf16;
    return true;
  };
  src.storage = options.storage;
  src.stored_int8 = [&file](const std::string& name, Int8Stored& out) {
    Int8Weight w;
    if (!file.int8_weight(name, w)) return false;
    const TensorInfo* info = file.find(name);
    out.values.assign(w.values, w.values + info->numel());
    file.release(name);
    out.scale = std::move(w.scale);
    out.input_scale = w.input_scale;
    out.input_zero_point = w.input_zero_point;
    return true;
  };
  return src;
}

const WeightFile& deref(const std::shared_ptr<const WeightFile>& file, const LoadOptions& options) {
  if (!file) throw Error(Status::bad_argument, "Model: the weight file is null");
  if (options.storage.precision == Precision::int8 && !file->has_int8())
    throw Error(Status::bad_argument, file->path() + ": precision int8: the file has no int8 tensors; quantise it with "
                                                     "m2d-convert quantize IN.m2dw OUT.m2dw --calibration PHRASES.npy");
  return *file;
}

}  // namespace

Model::Model(std::shared_ptr<const WeightFile> file, const LoadOptions& options)
    : Model(file, deref(file, options).config().arch, file_source(deref(file, options), options), options) {
#if defined(__GLIBC__)
  // Loading freed a layer's worth of temporaries per layer (fp32 copy, packing buffer); hand the
  // free pages back so that the resident set is the weights kept, not the load's high-water mark.
  malloc_trim(0);
#endif
}

}  // namespace m2d

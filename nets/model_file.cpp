// Model from a weight file. Kept apart from model.cpp so that code building a Model from another
// tensor source (tests, converters) does not link the file reader.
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

TensorReader file_reader(const WeightFile& file) {
  return [&file](const std::string& name, const std::vector<int64_t>& shape) {
    const TensorInfo* info = file.find(name);
    if (!info) throw Error(Status::bad_file, file.path() + ": tensor '" + name + "' is missing");
    if (info->shape != shape)
      throw Error(Status::bad_file, file.path() + ": tensor '" + name + "': shape " + shape_text(info->shape) +
                                        ", expected " + shape_text(shape) + " from m2d.arch.*");
    return file.read_f32(name);
  };
}

const WeightFile& deref(const std::shared_ptr<const WeightFile>& file) {
  if (!file) throw Error(Status::bad_argument, "Model: the weight file is null");
  return *file;
}

}  // namespace

Model::Model(std::shared_ptr<const WeightFile> file)
    : Model(file, deref(file).config().arch, file_reader(deref(file))) {}

}  // namespace m2d

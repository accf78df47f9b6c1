// The flat weight file (.m2dw): open (mmap, read-only, shared), validate, read tensors; write.
// The format is specified in weights_format.md; this is its only C++ reader and writer.
// A WeightFile is immutable after open() and safe to share between threads.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nets/model_config.h"

namespace m2d {

enum class DType : uint32_t { f32 = 0, f16 = 1, bf16 = 2 };
const char* dtype_name(DType d);

struct TensorInfo {
  std::string name;              // PyTorch state_dict name, e.g. "encoder.stages.2.1.conv2.weight"
  DType dtype = DType::f32;
  std::vector<int64_t> shape;
  uint64_t offset = 0;           // from the start of the data section, a multiple of 64
  uint64_t bytes = 0;
  int64_t numel() const;
};

// A name and the shape the metadata implies for it.
struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
};

// Every tensor a model with this configuration must carry, in canonical order (encoder, then
// decoders that are present, then predictor). BatchNorm layers contribute weight, bias,
// running_mean, running_var. The optional transition matrix "transition" [K,K] is not listed.
std::vector<TensorSpec> expected_tensors(const ModelConfig& config);
// Trainable parameter count (weights, biases, BN weight/bias; not running statistics), per
// network: "encoder", "decoder_mel", "decoder_melody", "decoder_rhythm", "predictor".
int64_t parameter_count(const ModelConfig& config, const std::string& network);

class WeightFile {
 public:
  // Maps and validates the whole file: magic, version, sizes, metadata, directory (every
  // expected tensor present with its shape, offsets inside the data section), checksum.
  // Throws Error(io_error | bad_file | unsupported) whose message starts with the path.
  static std::shared_ptr<const WeightFile> open(const std::string& path);
  ~WeightFile();
  WeightFile(const WeightFile&) = delete;
  WeightFile& operator=(const WeightFile&) = delete;

  const std::string& path() const { return path_; }
  const ModelConfig& config() const { return config_; }
  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const TensorInfo* find(const std::string& name) const;  // null when absent
  // The tensor as fp32 (converted from fp16/bf16 if stored so). Throws Error(bad_file) naming
  // the file and tensor when absent.
  std::vector<float> read_f32(const std::string& name) const;
  // Zero-copy view into the mapping; only for f32 tensors (throws otherwise).
  const float* f32_view(const std::string& name) const;
  bool has_transition() const { return find("transition") != nullptr; }
  uint32_t version() const { return version_; }
  uint64_t file_bytes() const { return file_bytes_; }

 private:
  WeightFile() = default;
  std::string path_;
  ModelConfig config_;
  std::vector<TensorInfo> tensors_;
  uint32_t version_ = 0;
  const uint8_t* map_ = nullptr;
  uint64_t file_bytes_ = 0;
  uint64_t data_offset_ = 0;
  struct Impl;
  friend struct Impl;
};

// Builds a weight file in memory and writes it atomically (temporary file, then rename).
class WeightWriter {
 public:
  explicit WeightWriter(ModelConfig config) : config_(std::move(config)) {}
  // Adds a tensor from fp32 data, stored as `dtype` (rounded to nearest even for fp16/bf16).
  void add(const std::string& name, const std::vector<int64_t>& shape, const float* data, DType dtype = DType::f32);
  // Throws Error(bad_argument) when a tensor expected_tensors() implies is missing or misshapen.
  void write(const std::string& path) const;
  const ModelConfig& config() const { return config_; }

 private:
  struct Pending {
    std::string name;
    std::vector<int64_t> shape;
    DType dtype;
    std::vector<uint8_t> bytes;
  };
  ModelConfig config_;
  std::vector<Pending> tensors_;
};

}  // namespace m2d

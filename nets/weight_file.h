// The flat weight file (.m2dw): open (mmap, read-only, shared), validate, read tensors; write.
// The format is specified in weights_format.md; this is its only C++ reader and writer.
// A WeightFile is immutable after open() and safe to share between threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/half.h"
#include "nets/model_config.h"

namespace m2d {

// i8: an int8 layer's weights (version 2; weights_format.md, "int8 tensors"), with companions.
enum class DType : uint32_t { f32 = 0, f16 = 1, bf16 = 2, i8 = 3 };
const char* dtype_name(DType d);
size_t dtype_bytes(DType d);  // 4, 2, 2, 1

// An int8 layer L (m2d-convert quantize) stores L.weight as i8 (symmetric, -127..127, unfolded:
// BatchNorm stays in its own tensors), L.weight_scale f32 [c_out] (w = i8 * scale[c], > 0) and
// L.input_quant f32 [2]: the scale of L's input (> 0) and its zero point (0: the input is >= 0;
// 128: it can be negative), u8 = clamp(round(x / scale) + zero point, 0, 255).
constexpr const char* kWeightScaleSuffix = ".weight_scale";
constexpr const char* kInputQuantSuffix = ".input_quant";
struct Int8Weight {
  const int8_t* values = nullptr;  // [c_out][...] as the f32 weight's shape; a view into the file
  std::vector<float> scale;        // [c_out]
  float input_scale = 1;
  int input_zero_point = 0;
};

// The reader's and the writer's scalar fp16/bf16 conversions are common/half.h's.

// One metadata value as stored (weights_format.md, "Metadata"). Arrays hold one element type.
enum class MetaType : uint32_t { i64 = 0, f64 = 1, boolean = 2, string = 3, array = 4 };
const char* meta_type_name(MetaType t);
struct MetaValue {
  MetaType type = MetaType::i64;
  MetaType elem_type = MetaType::i64;  // arrays only
  std::vector<int64_t> ints;           // i64 and boolean (0/1) values, one per element
  std::vector<double> floats;          // f64
  std::vector<std::string> strings;    // string
  size_t size() const;                 // element count (1 for scalars)
  std::string to_string() const;       // for m2d-convert info: 42, 0.5, "slaney", [3, 4, 6, 3]
};
struct MetaEntry {
  std::string key;
  MetaValue value;
};
// The metadata entries a writer stores for `config` (every m2d.* key of weights_format.md).
std::vector<MetaEntry> config_metadata(const ModelConfig& config);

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
  // The same checks but the checksum's (unless another check fails: then a damaged file is still
  // reported as a checksum mismatch), which verify() makes later, e.g. on a thread of its own
  // while the metadata is already in use; a file whose verify() throws must not be used further.
  static std::shared_ptr<const WeightFile> open_unverified(const std::string& path);
  void verify() const;  // throws open()'s checksum-mismatch Error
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
  // Zero-copy view of an f16 or bf16 tensor's 16-bit values (throws for f32).
  const uint16_t* half_view(const std::string& name) const;
  // An i8 weight with its scales (false, leaving `out` alone, when `name` is not stored as i8).
  bool int8_weight(const std::string& name, Int8Weight& out) const;
  bool has_int8() const;  // any i8 tensor (a file m2d-convert quantize wrote)
  // Footprint: a mapped file (LoadMode::map) gives the pages of a tensor (or of the whole file)
  // back to the page cache: they leave this process's RSS and fault back in, unchanged, on the
  // next access. open() ends with release_all() (the checksum read every page); a Model calls
  // release() on each tensor once it holds its own copy. No effect for LoadMode::copy. Views
  // stay valid. Safe from several threads (it changes no byte).
  void release(const std::string& name) const;
  void release_all() const;
  void release_range(uint64_t offset, uint64_t bytes) const;  // bytes from the file's start
  bool has_transition() const { return find("transition") != nullptr; }
  uint32_t version() const { return version_; }
  uint64_t file_bytes() const { return file_bytes_; }
  // Metadata keys this build does not know (kept for forward compatibility; m2d-convert copies
  // them into the files it writes).
  const std::vector<MetaEntry>& extra_metadata() const { return extra_metadata_; }
  uint64_t checksum() const { return checksum_; }  // XXH64 stored in (and verified against) the trailer

  // How open() gets the bytes. map: mmap(MAP_PRIVATE, PROT_READ), pages shared with every
  // process that maps the file; a file truncated *in place* while mapped can raise SIGBUS on a
  // later access (replacing it by rename, as m2d's writers do, is safe). copy: read() into
  // anonymous memory at open; the file may then change or vanish without effect.
  enum class LoadMode { map, copy };
  static std::shared_ptr<const WeightFile> open(const std::string& path, LoadMode mode);

 private:
  WeightFile() = default;
  std::string path_;
  ModelConfig config_;
  std::vector<TensorInfo> tensors_;
  uint32_t version_ = 0;
  const uint8_t* map_ = nullptr;
  bool mapped_ = false;  // LoadMode::map (release_* may drop pages)
  uint64_t file_bytes_ = 0;
  uint64_t data_offset_ = 0;
  uint64_t checksum_ = 0;
  std::vector<MetaEntry> extra_metadata_;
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
  // Stores an extra metadata entry (a key outside the m2d.* names this build writes; a key
  // this build writes itself is refused with Error(bad_argument)).
  void add_metadata(MetaEntry entry);
  // Adds an int8 layer: `weight_name` (= L.weight) as i8 [shape] with L.weight_scale and
  // L.input_quant (Int8Weight's meaning; checked at write()).
  void add_int8(const std::string& weight_name, const std::vector<int64_t>& shape, const int8_t* values,
                const std::vector<float>& scale, float input_scale, int input_zero_point);
  // Adds a tensor whose bytes are already in `dtype`'s little-endian encoding.
  void add_raw(const std::string& name, const std::vector<int64_t>& shape, DType dtype, const void* bytes);

 private:
  std::vector<MetaEntry> extra_metadata_;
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

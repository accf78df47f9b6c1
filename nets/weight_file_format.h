// Private to nets/weight_file*.cpp: the on-disk constants of weights_format.md, and the checks
// that the reader (bad_file) and the writer (bad_argument) share, so that whatever the writer
// accepts the reader opens.
#pragma once

#include <cstdint>
#include <string>

#include "common/error.h"
#include "common/version.h"
#include "nets/model_config.h"
#include "nets/weight_file.h"

namespace m2d {
namespace m2dw {

constexpr char kMagic[4] = {'M', '2', 'D', 'W'};
constexpr char kEndMagic[8] = {'M', '2', 'D', 'W', '_', 'E', 'N', 'D'};
constexpr uint32_t kVersion = formats::weight_file;  // common/version.h
constexpr uint32_t kByteOrder = 0x01020304;
constexpr uint32_t kHeaderBytes = 64;       // v1 header size; header_bytes may be larger later
constexpr uint32_t kTrailerBytes = 16;      // checksum + end magic
constexpr uint32_t kChecksumXXH64 = 1;      // XXH64, seed 0
constexpr uint64_t kAlignment = 64;         // data_offset and every tensor offset
// Limits that keep a corrupt count or length from driving a huge allocation or loop.
constexpr uint64_t kMaxMetadataCount = 1 << 16;
constexpr uint64_t kMaxTensorCount = 1 << 16;
constexpr uint64_t kMaxKeyBytes = 256;
constexpr uint64_t kMaxNameBytes = 1024;
constexpr uint64_t kMaxStringBytes = 1 << 20;
constexpr uint64_t kMaxArrayCount = 1 << 24;
constexpr uint32_t kMaxRank = 8;
constexpr int64_t kMaxDim = int64_t(1) << 31;

constexpr const char* kTransitionName = "transition";
constexpr uint32_t kFirstInt8Version = 2;  // i8 tensors and their companions

// The int8 layer a companion tensor (L.weight_scale, L.input_quant) belongs to: L; "" otherwise.
std::string int8_companion_layer(const std::string& name);
// One tensor as the int8 checks see it (the reader's mapping or the writer's pending bytes).
struct TensorBytes {
  const std::string* name;
  DType dtype;
  const std::vector<int64_t>* shape;
  const uint8_t* bytes;
};
// Every i8 tensor is an encoder/predictor weight of rank 2 or 4 with no -128, and has both
// companions (f32; scale [dim 0], finite, > 0; input_quant [2]: finite scale > 0, zero point 0 or
// 128); every companion has its i8 weight. Throws Error(status, where + ": tensor '...': ...").
void validate_int8(const std::vector<TensorBytes>& tensors, const std::string& where, Status status);

inline uint64_t align_up(uint64_t x) { return (x + kAlignment - 1) / kAlignment * kAlignment; }

// Range checks of every architecture, front-end and input setting, and of the dance arrays.
// Throws Error(status, where + ": m2d.<key> = <value> ...").
void validate_config(const ModelConfig& c, const std::string& where, Status status);
// The transition matrix: [K,K], finite, non-negative, every row sums to 1 within 1e-3.
void validate_transition(const float* m, int64_t k, const std::string& where, Status status);

std::string hex(uint64_t x);                 // "0x1a3c000"
std::string shape_string(const std::vector<int64_t>& shape);  // "[256,256,3,3]"
std::string quoted(const std::string& s);    // 'name' with non-printable bytes as \xNN

}  // namespace m2dw
}  // namespace m2d

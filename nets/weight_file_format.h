// Private to nets/weight_file*.cpp: the on-disk constants of weights_format.md, and the checks
// that the reader (bad_file) and the writer (bad_argument) share, so that whatever the writer
// accepts the reader opens.
#pragma once

#include <cstdint>
#include <string>

#include "common/error.h"
#include "common/version.h"
#include "nets/model_config.h"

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

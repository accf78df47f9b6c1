// libFuzzer target: the weight-file reader (nets/weight_file.h) and the Model built from it.
// Input: the file's bytes plus one control byte at the end. Unless control bit 0 is set, the
// header's file_bytes, the end marker and the XXH64 trailer are recomputed over the mutated
// bytes first, so that mutations reach the metadata and directory parsers behind the checksum
// (the raw path still covers the checksum itself). Bit 1 selects LoadMode::copy over map.
// Anything but an opened file or an m2d::Error(bad_file | unsupported) is a finding.
#include <xxhash.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "common/error.h"
#include "fuzz/fuzz_util.h"
#include "nets/model.h"
#include "nets/weight_file.h"

namespace {
constexpr size_t kHeaderBytes = 64, kTrailerBytes = 16;
constexpr size_t kFileBytesOffset = 48;  // weights_format.md: header.file_bytes
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t control = data[size - 1];
  std::string bytes(reinterpret_cast<const char*>(data), size - 1);
  if (!(control & 1) && bytes.size() >= kHeaderBytes + kTrailerBytes) {
    const uint64_t n = bytes.size();
    std::memcpy(&bytes[kFileBytesOffset], &n, 8);
    std::memcpy(&bytes[n - 8], "M2DW_END", 8);
    const uint64_t h = XXH64(bytes.data(), n - kTrailerBytes, 0);
    std::memcpy(&bytes[n - kTrailerBytes], &h, 8);
  }
  const std::string path = m2d_fuzz::scratch_dir() + "/model.m2dw";
  m2d_fuzz::write_bytes(path, bytes.data(), bytes.size());
  const auto mode = (control & 2) ? m2d::WeightFile::LoadMode::copy : m2d::WeightFile::LoadMode::map;
  try {
    auto file = m2d::WeightFile::open(path, mode);
    for (const m2d::TensorInfo& t : file->tensors()) {
      const std::vector<float> v = file->read_f32(t.name);
      if (static_cast<int64_t>(v.size()) != t.numel()) std::abort();
    }
    // Building the graph reads every tensor again against the shapes the metadata implies.
    if (file->file_bytes() < (1u << 20)) {
      m2d::Model model(file);
      (void)model;
    }
  } catch (const m2d::Error& e) {
    if (e.status() != m2d::Status::bad_file && e.status() != m2d::Status::unsupported) std::abort();
  }
  return 0;
}

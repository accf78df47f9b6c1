// libFuzzer target: the NPY reader (common/npy.h) on arbitrary bytes. Anything but a parsed
// array or an m2d::Error(bad_file) is a finding; a parsed array must be self-consistent.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "common/error.h"
#include "common/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const m2d::NpyArray a = m2d::npy_parse("fuzz.npy", data, size);
    // The header's shape was checked against the data section, so the element count is bounded
    // by the input's size and converting touches exactly the bytes that are there.
    const auto f = a.to_float();
    if (static_cast<int64_t>(f.size()) != a.size()) std::abort();
  } catch (const m2d::Error& e) {
    if (e.status() != m2d::Status::bad_file) std::abort();
  }
  return 0;
}

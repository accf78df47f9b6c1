// NumPy .npy files (format versions 1.0-3.0), little-endian, C order. Enough of the format for
// m2d's inputs and outputs: float16/float32/float64/int32/int64/uint8/bool arrays of any rank.
// Reading validates every header field against the file's size and names the file on failure.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace m2d {

enum class NpyDtype { f16, f32, f64, i32, i64, u8, boolean };

struct NpyArray {
  NpyDtype dtype = NpyDtype::f32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;  // element data, C order, little-endian

  int64_t size() const;                 // number of elements
  std::vector<float> to_float() const;  // converts any dtype to float32
};

// Parses an .npy image held in memory; `name` is used in error messages.
NpyArray npy_parse(const std::string& name, const uint8_t* data, size_t bytes);
// Reads an .npy file. Throws Error(io_error) when it can't be read, Error(bad_file) when it
// is not a valid .npy (truncated, bad magic, unsupported dtype or order, size mismatch).
NpyArray npy_read(const std::string& path);

// Serialises a float32 / int64 array to an .npy image (version 1.0).
std::string npy_serialize_f32(const float* data, const std::vector<int64_t>& shape);
// float16 (IEEE binary16, round to nearest even; finite values beyond 65504 become inf).
std::string npy_serialize_f16(const float* data, const std::vector<int64_t>& shape);
std::string npy_serialize_i64(const int64_t* data, const std::vector<int64_t>& shape);
// Writes atomically (temporary file, then rename).
void npy_write_f32(const std::string& path, const float* data, const std::vector<int64_t>& shape);
void npy_write_i64(const std::string& path, const int64_t* data, const std::vector<int64_t>& shape);

}  // namespace m2d

#include "common/npy.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/half.h"

namespace m2d {
namespace {

constexpr size_t kMaxHeaderBytes = 1 << 16;  // real headers are < 200 bytes; refuse giants

[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw Error(Status::bad_file, name + ": not a valid .npy file: " + what);
}

size_t dtype_bytes(NpyDtype d) {
  switch (d) {
    case NpyDtype::f16: return 2;
    case NpyDtype::f32: case NpyDtype::i32: return 4;
    case NpyDtype::f64: case NpyDtype::i64: return 8;
    case NpyDtype::u8: case NpyDtype::boolean: return 1;
  }
  return 1;
}

// Finds the value text of a key in the header dict: "'key': value".
std::string dict_value(const std::string& name, const std::string& header, const std::string& key) {
  size_t k = header.find("'" + key + "'");
  if (k == std::string::npos) fail(name, "header has no '" + key + "' key");
  size_t colon = header.find(':', k);
  if (colon == std::string::npos) fail(name, "header key '" + key + "' has no value");
  size_t start = header.find_first_not_of(' ', colon + 1);
  if (start == std::string::npos) fail(name, "header key '" + key + "' has no value");
  size_t end;
  if (header[start] == '(') {
    end = header.find(')', start);
    if (end == std::string::npos) fail(name, "unterminated shape tuple");
    return header.substr(start, end - start + 1);
  }
  if (header[start] == '\'') {
    end = header.find('\'', start + 1);
    if (end == std::string::npos) fail(name, "unterminated string for '" + key + "'");
    return header.substr(start + 1, end - start - 1);
  }
  end = header.find_first_of(",}", start);
  if (end == std::string::npos) fail(name, "header key '" + key + "' is unterminated");
  return header.substr(start, end - start);
}

std::string header_for(const char* descr, const std::vector<int64_t>& shape) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) {
    dims += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) dims += ",";
    if (i + 1 < shape.size()) dims += " ";
  }
  std::string dict = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  // magic(6) + version(2) + len(2) + dict + padding + '\n' is a multiple of 64.
  size_t total = 10 + dict.size() + 1;
  size_t padded = (total + 63) / 64 * 64;
  dict.append(padded - total, ' ');
  dict += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  uint16_t len = static_cast<uint16_t>(dict.size());
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>(len >> 8);
  return out + dict;
}

}  // namespace

int64_t NpyArray::size() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<float> NpyArray::to_float() const {
  std::vector<float> out(static_cast<size_t>(size()));
  const uint8_t* p = bytes.data();
  for (size_t i = 0; i < out.size(); ++i) {
    switch (dtype) {
      case NpyDtype::f16: { uint16_t v; std::memcpy(&v, p + 2 * i, 2); out[i] = f16_to_f32(v); break; }
      case NpyDtype::f32: { float v; std::memcpy(&v, p + 4 * i, 4); out[i] = v; break; }
      case NpyDtype::f64: { double v; std::memcpy(&v, p + 8 * i, 8); out[i] = static_cast<float>(v); break; }
      case NpyDtype::i32: { int32_t v; std::memcpy(&v, p + 4 * i, 4); out[i] = static_cast<float>(v); break; }
      case NpyDtype::i64: { int64_t v; std::memcpy(&v, p + 8 * i, 8); out[i] = static_cast<float>(v); break; }
      case NpyDtype::u8: case NpyDtype::boolean: out[i] = p[i]; break;
    }
  }
  return out;
}

NpyArray npy_parse(const std::string& name, const uint8_t* data, size_t bytes) {
  if (bytes < 10) fail(name, "file is " + std::to_string(bytes) + " bytes, shorter than the 10-byte preamble");
  if (std::memcmp(data, "\x93NUMPY", 6) != 0) fail(name, "missing the \\x93NUMPY magic");
  const int major = data[6];
  size_t header_len, offset;
  if (major == 1) {
    header_len = data[8] | (data[9] << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes < 12) fail(name, "truncated preamble");
    header_len = data[8] | (data[9] << 8) | (size_t(data[10]) << 16) | (size_t(data[11]) << 24);
    offset = 12;
  } else {
    fail(name, "unsupported format version " + std::to_string(major));
  }
  if (header_len > kMaxHeaderBytes) fail(name, "header of " + std::to_string(header_len) + " bytes is implausibly large");
  if (offset + header_len > bytes) fail(name, "header runs past the end of the file");
  const std::string header(reinterpret_cast<const char*>(data + offset), header_len);

  NpyArray arr;
  const std::string descr = dict_value(name, header, "descr");
  if (descr == "<f2") arr.dtype = NpyDtype::f16;
  else if (descr == "<f4") arr.dtype = NpyDtype::f32;
  else if (descr == "<f8") arr.dtype = NpyDtype::f64;
  else if (descr == "<i4") arr.dtype = NpyDtype::i32;
  else if (descr == "<i8") arr.dtype = NpyDtype::i64;
  else if (descr == "|u1") arr.dtype = NpyDtype::u8;
  else if (descr == "|b1") arr.dtype = NpyDtype::boolean;
  else fail(name, "dtype '" + descr + "' is not supported (use float16, float32, float64, int32, int64, uint8 or bool, little-endian)");
  if (dict_value(name, header, "fortran_order").find("False") == std::string::npos)
    fail(name, "Fortran-order arrays are not supported (save with np.ascontiguousarray)");

  const std::string shape = dict_value(name, header, "shape");  // "(a, b, )"
  size_t pos = 1;
  while (pos < shape.size()) {
    size_t next = shape.find_first_of(",)", pos);
    if (next == std::string::npos) break;
    std::string tok = shape.substr(pos, next - pos);
    tok.erase(0, tok.find_first_not_of(' '));
    tok.erase(tok.find_last_not_of(' ') + 1);
    if (!tok.empty()) {
      char* end = nullptr;
      long long v = std::strtoll(tok.c_str(), &end, 10);
      if (*end != '\0' || v < 0) fail(name, "bad dimension '" + tok + "' in shape " + shape);
      arr.shape.push_back(v);
    }
    pos = next + 1;
  }

  // NpyArray::size() multiplies the dimensions in int64: a shape whose product overflows must
  // not get that far, even when a zero dimension or a 128-bit wrap would make the byte count fit.
  int64_t count = 1;
  for (int64_t d : arr.shape)
    if (__builtin_mul_overflow(count, d, &count)) fail(name, "shape " + shape + " has more elements than fit in 64 bits");
  const size_t elem = dtype_bytes(arr.dtype);
  const unsigned __int128 want = static_cast<unsigned __int128>(elem) * static_cast<uint64_t>(count);
  const size_t have = bytes - offset - header_len;
  if (want != have)
    fail(name, "shape " + shape + " of " + descr + " needs " +
                   (want > std::numeric_limits<uint64_t>::max() ? std::string("too many") : std::to_string(static_cast<uint64_t>(want))) +
                   " data bytes, the file has " + std::to_string(have));
  arr.bytes.assign(data + offset + header_len, data + bytes);
  return arr;
}

NpyArray npy_read(const std::string& path) {
  const std::string content = read_file(path);
  return npy_parse(path, reinterpret_cast<const uint8_t*>(content.data()), content.size());
}

std::string npy_serialize_f32(const float* data, const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  std::string out = header_for("<f4", shape);
  out.append(reinterpret_cast<const char*>(data), static_cast<size_t>(n) * 4);
  return out;
}

std::string npy_serialize_f16(const float* data, const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  std::string out = header_for("<f2", shape);
  out.reserve(out.size() + static_cast<size_t>(n) * 2);
  for (int64_t i = 0; i < n; ++i) {
    const uint16_t h = f32_to_f16(data[i]);
    out += static_cast<char>(h & 0xff);
    out += static_cast<char>(h >> 8);
  }
  return out;
}

std::string npy_serialize_i64(const int64_t* data, const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  std::string out = header_for("<i8", shape);
  out.append(reinterpret_cast<const char*>(data), static_cast<size_t>(n) * 8);
  return out;
}

void npy_write_f32(const std::string& path, const float* data, const std::vector<int64_t>& shape) {
  write_file_atomic(path, npy_serialize_f32(data, shape));
}

void npy_write_i64(const std::string& path, const int64_t* data, const std::vector<int64_t>& shape) {
  write_file_atomic(path, npy_serialize_i64(data, shape));
}

}  // namespace m2d

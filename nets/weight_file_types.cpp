// dtypes, fp16/bf16 conversion, metadata values and the small formatting helpers of messages.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>

#include "common/error.h"
#include "nets/weight_file.h"
#include "nets/weight_file_format.h"

namespace m2d {

const char* dtype_name(DType d) {
  switch (d) {
    case DType::f32: return "f32";
    case DType::f16: return "f16";
    case DType::bf16: return "bf16";
    case DType::i8: return "i8";
  }
  return "?";
}

size_t dtype_bytes(DType d) { return d == DType::f32 ? 4 : d == DType::i8 ? 1 : 2; }


const char* meta_type_name(MetaType t) {
  switch (t) {
    case MetaType::i64: return "i64";
    case MetaType::f64: return "f64";
    case MetaType::boolean: return "bool";
    case MetaType::string: return "string";
    case MetaType::array: return "array";
  }
  return "?";
}

size_t MetaValue::size() const {
  if (type != MetaType::array) return 1;
  switch (elem_type) {
    case MetaType::f64: return floats.size();
    case MetaType::string: return strings.size();
    default: return ints.size();
  }
}

namespace {
std::string element_string(const MetaValue& v, MetaType t, size_t i) {
  std::ostringstream os;
  switch (t) {
    case MetaType::i64: os << v.ints[i]; break;
    case MetaType::boolean: os << (v.ints[i] ? "true" : "false"); break;
    case MetaType::f64: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.9g", v.floats[i]);
      os << buf;
      break;
    }
    case MetaType::string: {
      std::string q = m2dw::quoted(v.strings[i]);
      os << '"' << q.substr(1, q.size() - 2) << '"';
      break;
    }
    case MetaType::array: os << "?"; break;
  }
  return os.str();
}
}  // namespace

std::string MetaValue::to_string() const {
  if (type != MetaType::array) return element_string(*this, type, 0);
  std::string s = "[";
  const size_t n = size(), shown = n > 8 ? 6 : n;
  for (size_t i = 0; i < shown; ++i) s += (i ? ", " : "") + element_string(*this, elem_type, i);
  if (shown < n) s += ", ... (" + std::to_string(n) + " " + meta_type_name(elem_type) + ")";
  return s + "]";
}

namespace m2dw {

std::string hex(uint64_t x) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%llx", static_cast<unsigned long long>(x));
  return buf;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
  return s + "]";
}

std::string quoted(const std::string& s) {
  std::string q = "'";
  const size_t shown = s.size() > 200 ? 200 : s.size();
  for (size_t i = 0; i < shown; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != '\'') {
      q += char(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      q += buf;
    }
  }
  if (shown < s.size()) q += "...";
  return q + "'";
}

}  // namespace m2dw
}  // namespace m2d

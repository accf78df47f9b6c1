#include "npz.h"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"

namespace m2d_test {
namespace {

uint32_t u16(const std::string& b, size_t at) {
  return static_cast<uint8_t>(b[at]) | (static_cast<uint32_t>(static_cast<uint8_t>(b[at + 1])) << 8);
}
uint32_t u32(const std::string& b, size_t at) { return u16(b, at) | (u16(b, at + 2) << 16); }
uint64_t u64(const std::string& b, size_t at) { return u32(b, at) | (static_cast<uint64_t>(u32(b, at + 4)) << 32); }

[[noreturn]] void bad(const std::string& path, const std::string& what) {
  throw m2d::Error(m2d::Status::bad_file, path + ": " + what);
}

}  // namespace

std::map<std::string, m2d::NpyArray> npz_read(const std::string& path, const std::vector<std::string>& only) {
  const std::string b = m2d::read_file(path);
  if (b.size() < 22) bad(path, "too small for a zip archive");
  size_t eocd = std::string::npos;
  for (size_t i = b.size() - 22 + 1; i-- > 0 && i + 65557 >= b.size();) {
    if (u32(b, i) == 0x06054b50) {
      eocd = i;
      break;
    }
  }
  if (eocd == std::string::npos) bad(path, "no zip end-of-central-directory record");
  const uint32_t entries = u16(b, eocd + 10);
  size_t at = u32(b, eocd + 16);
  std::map<std::string, m2d::NpyArray> out;
  for (uint32_t e = 0; e < entries; ++e) {
    if (at + 46 > b.size() || u32(b, at) != 0x02014b50) bad(path, "bad central directory entry " + std::to_string(e));
    const uint32_t method = u16(b, at + 10);
    uint64_t csize = u32(b, at + 20), usize = u32(b, at + 24);
    const uint32_t name_len = u16(b, at + 28), extra_len = u16(b, at + 30), comment_len = u16(b, at + 32);
    uint64_t local = u32(b, at + 42);
    if (at + 46 + name_len + extra_len > b.size()) bad(path, "truncated central directory");
    const std::string name = b.substr(at + 46, name_len);
    // zip64 extended information: the 0xFFFFFFFF fields, in order usize, csize, offset.
    for (size_t x = at + 46 + name_len; x + 4 <= at + 46 + name_len + extra_len;) {
      const uint32_t id = u16(b, x), len = u16(b, x + 2);
      if (id == 0x0001) {
        size_t p = x + 4;
        if (usize == 0xFFFFFFFFu) { usize = u64(b, p); p += 8; }
        if (csize == 0xFFFFFFFFu) { csize = u64(b, p); p += 8; }
        if (local == 0xFFFFFFFFu) { local = u64(b, p); p += 8; }
      }
      x += 4 + len;
    }
    at += 46 + name_len + extra_len + comment_len;
    std::string key = name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    if (!only.empty() && std::find(only.begin(), only.end(), key) == only.end()) continue;
    if (local + 30 > b.size() || u32(b, local) != 0x04034b50) bad(path, name + ": bad local header");
    const size_t data = local + 30 + u16(b, local + 26) + u16(b, local + 28);
    if (data + csize > b.size()) bad(path, name + ": truncated member");
    std::vector<uint8_t> raw(usize);
    if (method == 0) {
      if (csize != usize) bad(path, name + ": stored member with differing sizes");
      std::memcpy(raw.data(), b.data() + data, usize);
    } else if (method == 8) {
      z_stream zs{};
      if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) bad(path, "zlib init failed");
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(b.data() + data));
      zs.avail_in = static_cast<uInt>(csize);
      zs.next_out = raw.data();
      zs.avail_out = static_cast<uInt>(usize);
      const int rc = inflate(&zs, Z_FINISH);
      inflateEnd(&zs);
      if (rc != Z_STREAM_END || zs.total_out != usize) bad(path, name + ": inflate failed");
    } else {
      bad(path, name + ": compression method " + std::to_string(method) + " is not stored or deflate");
    }
    out[key] = m2d::npy_parse(path + ":" + name, raw.data(), raw.size());
  }
  return out;
}

}  // namespace m2d_test

// The .m2dw reader. Order of checks: the header and the file size (so that the trailer can be
// found), the checksum (a damaged file says so before anything is parsed from it), then the
// metadata and the directory with every length checked against the bytes left before the data
// section, then the tensors against what the metadata implies. weights_format.md is the spec.
#include "nets/weight_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>
#include <set>

#include "common/error.h"
#include "nets/weight_file_format.h"

namespace m2d {

using m2dw::hex;
using m2dw::quoted;
using m2dw::shape_string;

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

namespace {

template <class T>
T load(const uint8_t* p) {  // the format is little-endian and so is every target of this build
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Reads the metadata and directory, both of which must end before the data section.
class Cursor {
 public:
  Cursor(const std::string& path, const uint8_t* base, uint64_t pos, uint64_t end)
      : path_(path), base_(base), pos_(pos), end_(end) {}
  uint64_t pos() const { return pos_; }
  // `what` says which field of which entry, so a truncation names it.
  void need(uint64_t n, const std::string& what) const {
    if (n > end_ - pos_) {
      throw Error(Status::bad_file, path_ + ": " + what + " at offset " + hex(pos_) + " needs " + std::to_string(n) +
                                        " bytes, only " + std::to_string(end_ - pos_) +
                                        " are left before the data section at " + hex(end_) +
                                        " (a corrupt length, or a file truncated and re-padded)");
    }
  }
  template <class T>
  T get(const std::string& what) {
    need(sizeof(T), what);
    T v = load<T>(base_ + pos_);
    pos_ += sizeof(T);
    return v;
  }
  std::string bytes(uint64_t n, const std::string& what) {
    need(n, what);
    std::string s(reinterpret_cast<const char*>(base_ + pos_), size_t(n));
    pos_ += n;
    return s;
  }
  // A u64 length then that many bytes, the length capped by `limit`.
  std::string string(uint64_t limit, const std::string& what) {
    const uint64_t at = pos_;
    const uint64_t n = get<uint64_t>(what + " length");
    if (n > limit) {
      throw Error(Status::bad_file, path_ + ": " + what + " at offset " + hex(at) + ": length " + std::to_string(n) +
                                        " exceeds the limit of " + std::to_string(limit) + " bytes");
    }
    return bytes(n, what);
  }
  uint64_t left() const { return end_ - pos_; }

 private:
  const std::string& path_;
  const uint8_t* base_;
  uint64_t pos_, end_;
};

bool printable_name(const std::string& s) {
  if (s.empty()) return false;
  for (unsigned char c : s) {
    if (c <= 0x20 || c >= 0x7f) return false;
  }
  return true;
}

MetaType meta_type(uint32_t raw, bool in_array, const std::string& path, const std::string& what, uint64_t at) {
  if (raw > uint32_t(MetaType::array) || (in_array && raw == uint32_t(MetaType::array))) {
    throw Error(Status::bad_file, path + ": " + what + " at offset " + hex(at) + ": value type " + std::to_string(raw) +
                                      (in_array ? " is not an array element type (0 i64, 1 f64, 2 bool, 3 string)"
                                                : " is unknown (0 i64, 1 f64, 2 bool, 3 string, 4 array)"));
  }
  return MetaType(raw);
}

void read_element(Cursor& c, MetaType t, MetaValue& v, const std::string& path, const std::string& what) {
  switch (t) {
    case MetaType::i64: v.ints.push_back(c.get<int64_t>(what)); break;
    case MetaType::f64: v.floats.push_back(c.get<double>(what)); break;
    case MetaType::boolean: {
      const uint64_t at = c.pos();
      const uint8_t b = c.get<uint8_t>(what);
      if (b > 1) {
        throw Error(Status::bad_file, path + ": " + what + " at offset " + hex(at) + ": bool byte is " +
                                          std::to_string(b) + ", expected 0 or 1");
      }
      v.ints.push_back(b);
      break;
    }
    case MetaType::string: v.strings.push_back(c.string(m2dw::kMaxStringBytes, what)); break;
    case MetaType::array: break;  // refused by meta_type()
  }
}

uint64_t min_element_bytes(MetaType t) { return t == MetaType::boolean ? 1 : 8; }

// Typed access to the parsed metadata, for building the ModelConfig.
class MetaReader {
 public:
  MetaReader(const std::string& path, std::map<std::string, MetaValue>& values) : path_(path), values_(values) {}

  const MetaValue* take(const char* key) {
    auto it = values_.find(key);
    if (it == values_.end()) return nullptr;
    taken_.insert(key);
    return &it->second;
  }
  [[noreturn]] void wrong_type(const char* key, const MetaValue& v, const char* expected) {
    std::string found = meta_type_name(v.type);
    if (v.type == MetaType::array) found += std::string(" of ") + meta_type_name(v.elem_type);
    throw Error(Status::bad_file, path_ + ": metadata key '" + key + "' is " + found + ", expected " + expected);
  }
  [[noreturn]] void missing(const char* key) {
    throw Error(Status::bad_file, path_ + ": metadata key '" + key +
                                      "' is missing (every m2d.arch.* key is required; re-export with tools/convert.py)");
  }
  void int_value(const char* key, int& dst, bool required) {
    const MetaValue* v = take(key);
    if (!v) {
      if (required) missing(key);
      return;
    }
    if (v->type != MetaType::i64) wrong_type(key, *v, "i64");
    if (v->ints[0] < -(int64_t(1) << 31) || v->ints[0] >= (int64_t(1) << 31)) {
      throw Error(Status::bad_file, path_ + ": metadata key '" + key + "' = " + std::to_string(v->ints[0]) +
                                        " does not fit in 32 bits");
    }
    dst = int(v->ints[0]);
  }
  void bool_value(const char* key, bool& dst, bool required) {
    const MetaValue* v = take(key);
    if (!v) {
      if (required) missing(key);
      return;
    }
    if (v->type != MetaType::boolean) wrong_type(key, *v, "bool");
    dst = v->ints[0] != 0;
  }
  void float_value(const char* key, float& dst) {
    const MetaValue* v = take(key);
    if (!v) return;
    // an i64 is accepted too: a writer in another language may not keep 40 and 40.0 apart
    if (v->type == MetaType::f64) {
      dst = float(v->floats[0]);
    } else if (v->type == MetaType::i64) {
      dst = float(v->ints[0]);
    } else {
      wrong_type(key, *v, "f64");
    }
  }
  void string_value(const char* key, std::string& dst) {
    const MetaValue* v = take(key);
    if (!v) return;
    if (v->type != MetaType::string) wrong_type(key, *v, "string");
    dst = v->strings[0];
  }
  const MetaValue* array(const char* key, MetaType elem, const char* expected) {
    const MetaValue* v = take(key);
    if (!v) return nullptr;
    if (v->type != MetaType::array || v->elem_type != elem) wrong_type(key, *v, expected);
    return v;
  }
  bool taken(const std::string& key) const { return taken_.count(key) != 0; }

 private:
  const std::string& path_;
  std::map<std::string, MetaValue>& values_;
  std::set<std::string> taken_;
};

ModelConfig parse_config(const std::string& path, std::map<std::string, MetaValue>& values, MetaReader& r) {
  ModelConfig c;
  ArchConfig& a = c.arch;
  r.int_value("m2d.arch.base_width", a.base_width, true);
  const MetaValue* blocks = r.array("m2d.arch.blocks", MetaType::i64, "array of 4 i64");
  if (!blocks) r.missing("m2d.arch.blocks");
  if (blocks->ints.size() != 4) {
    throw Error(Status::bad_file, path + ": metadata key 'm2d.arch.blocks' has " + std::to_string(blocks->ints.size()) +
                                      " entries, expected 4 (bottlenecks per stage)");
  }
  for (int s = 0; s < 4; ++s) {
    const int64_t v = blocks->ints[s];
    a.blocks[s] = (v < 0 || v > 1 << 20) ? -1 : int(v);  // out of range: validate_config says so
  }
  r.int_value("m2d.arch.expansion", a.expansion, true);
  r.int_value("m2d.arch.embed_dim", a.embed_dim, true);
  r.int_value("m2d.arch.predictor_hidden", a.predictor_hidden, true);
  r.int_value("m2d.arch.se_width", a.se_width, true);
  r.int_value("m2d.arch.resatt_blocks", a.resatt_blocks, true);
  r.bool_value("m2d.arch.resatt_shortcut", a.resatt_shortcut, true);
  r.int_value("m2d.arch.num_classes", a.num_classes, true);
  int decoders = 0;
  r.int_value("m2d.arch.decoders", decoders, true);
  if (decoders < 0 || decoders > 7) {
    throw Error(Status::bad_file, path + ": metadata key 'm2d.arch.decoders' = " + std::to_string(decoders) +
                                      " has bits other than 1 (D1 mel), 2 (D2 melody), 4 (D3 rhythm)");
  }
  a.has_decoder_mel = decoders & 1;
  a.has_decoder_melody = decoders & 2;
  a.has_decoder_rhythm = decoders & 4;
  r.int_value("m2d.arch.input_frames", a.input_frames, true);
  r.int_value("m2d.arch.input_bands", a.input_bands, true);

  FrontendConfig& f = c.frontend;
  r.int_value("m2d.frontend.sample_rate", f.sample_rate, false);
  r.int_value("m2d.frontend.n_fft", f.n_fft, false);
  r.int_value("m2d.frontend.hop_length", f.hop_length, false);
  r.int_value("m2d.frontend.n_mels", f.n_mels, false);
  r.float_value("m2d.frontend.fmin", f.fmin);
  r.float_value("m2d.frontend.fmax", f.fmax);
  r.float_value("m2d.frontend.power", f.power);
  r.bool_value("m2d.frontend.center", f.center, false);
  r.string_value("m2d.frontend.mel_scale", f.mel_scale);
  r.string_value("m2d.frontend.mel_norm", f.mel_norm);
  r.float_value("m2d.frontend.amin", f.amin);
  r.float_value("m2d.frontend.top_db", f.top_db);
  r.string_value("m2d.frontend.db_ref", f.db_ref);
  r.float_value("m2d.input.norm_offset", c.input.norm_offset);
  r.float_value("m2d.input.norm_scale", c.input.norm_scale);
  r.string_value("m2d.input.time_resize", c.input.time_resize);
  r.string_value("m2d.model.id", c.model_id);
  if (const MetaValue* v = r.array("m2d.model.dance_ids", MetaType::string, "array of string")) c.dance_ids = v->strings;
  if (const MetaValue* v = r.array("m2d.model.dance_names", MetaType::string, "array of string")) c.dance_names = v->strings;
  if (const MetaValue* v = r.array("m2d.model.dance_beats", MetaType::i64, "array of i64")) {
    for (int64_t b : v->ints) c.dance_beats.push_back(b < 0 || b > (1 << 20) ? -1 : int(b));
  }
  m2dw::validate_config(c, path, Status::bad_file);
  return c;
}

[[noreturn]] void sys_fail(const std::string& path, const char* what) {
  throw Error(Status::io_error, path + ": " + what + ": " + std::strerror(errno));
}

// The file's bytes as a private mapping: the file itself (map) or anonymous memory it was read
// into (copy). Either way the destructor has one munmap to do.
const uint8_t* map_file(const std::string& path, WeightFile::LoadMode mode, uint64_t& size) {
  // O_NONBLOCK: a FIFO given by mistake is refused below instead of blocking open() forever
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) sys_fail(path, "cannot open weight file");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st;
  if (::fstat(fd, &st) != 0) sys_fail(path, "cannot stat");
  if (!S_ISREG(st.st_mode)) throw Error(Status::io_error, path + ": not a regular file");
  size = uint64_t(st.st_size);
  const uint64_t minimum = m2dw::kHeaderBytes + m2dw::kTrailerBytes;
  if (size < minimum) {
    throw Error(Status::bad_file, path + ": truncated: the header and trailer need " + std::to_string(minimum) +
                                      " bytes, file has " + std::to_string(size));
  }
  if (mode == WeightFile::LoadMode::map) {
    // No MAP_POPULATE: the checksum walks the file once and drops each chunk's pages behind it
    // (checksum_and_release), so the mapping never holds the whole file in this process's RSS.
    void* p = ::mmap(nullptr, size_t(size), PROT_READ, MAP_PRIVATE, fd, 0);
    if (p == MAP_FAILED) sys_fail(path, "cannot map");
    return static_cast<const uint8_t*>(p);
  }
  void* p = ::mmap(nullptr, size_t(size), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw Error(Status::out_of_memory, path + ": cannot allocate " + std::to_string(size) + " bytes to read it into");
  uint8_t* dst = static_cast<uint8_t*>(p);
  uint64_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd, dst + done, size_t(std::min<uint64_t>(size - done, 1 << 26)), off_t(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int saved = errno;
      ::munmap(p, size_t(size));
      errno = saved;
      if (n < 0) sys_fail(path, "read failed");
      throw Error(Status::bad_file, path + ": the file shrank to " + std::to_string(done) + " bytes while being read (" +
                                        std::to_string(size) + " at open); was it being rewritten?");
    }
    done += uint64_t(n);
  }
  ::mprotect(p, size_t(size), PROT_READ);
  return dst;
}

}  // namespace

struct WeightFile::Impl {
  // XXH64 of the first `bytes` bytes. A mapped file drops each 8 MiB chunk's pages once hashed:
  // they stay in the page cache (shared, not this process's RSS) and fault back in when a
  // tensor is read.
  static uint64_t checksum_and_release(const WeightFile& w, size_t bytes) {
    if (!w.mapped_) return XXH64(w.map_, bytes, 0);
    XXH64_state_t* st = XXH64_createState();
    if (!st) throw Error(Status::out_of_memory, w.path_ + ": cannot allocate the checksum state");
    XXH64_reset(st, 0);
    constexpr size_t kChunk = size_t(8) << 20;
    for (size_t at = 0; at < bytes; at += kChunk) {
      const size_t len = std::min(kChunk, bytes - at);
      XXH64_update(st, w.map_ + at, len);
      w.release_range(at, len);
    }
    const uint64_t h = XXH64_digest(st);
    XXH64_freeState(st);
    return h;
  }

  static void parse(WeightFile& w, bool verify_now) {
    const std::string& path = w.path_;
    const uint8_t* m = w.map_;
    const uint64_t size = w.file_bytes_;

    // ---- header ----
    if (std::memcmp(m, m2dw::kMagic, 4) != 0) {
      throw Error(Status::bad_file, path + ": not an m2d weight file (magic " + quoted(std::string(reinterpret_cast<const char*>(m), 4)) +
                                        ", expected 'M2DW'; convert a PyTorch checkpoint with tools/convert.py)");
    }
    const uint32_t version = load<uint32_t>(m + 4);
    const uint32_t byte_order = load<uint32_t>(m + 8);
    if (byte_order != m2dw::kByteOrder) {
      throw Error(Status::bad_file, path + ": byte-order mark " + hex(byte_order) +
                                        ", expected 0x1020304 (the format is little-endian; the writer ignored that)");
    }
    if (version == 0) throw Error(Status::bad_file, path + ": version 0 is not a format version (header damaged?)");
    if (version > m2dw::kVersion) {
      throw Error(Status::unsupported, path + ": version " + std::to_string(version) + " is newer than this build reads (<= " +
                                           std::to_string(m2dw::kVersion) + "); update m2d or re-export with tools/convert.py");
    }
    w.version_ = version;
    const uint32_t header_bytes = load<uint32_t>(m + 12);
    const uint64_t metadata_count = load<uint64_t>(m + 16);
    const uint64_t tensor_count = load<uint64_t>(m + 24);
    const uint64_t data_offset = load<uint64_t>(m + 32);
    const uint64_t data_bytes = load<uint64_t>(m + 40);
    const uint64_t file_bytes = load<uint64_t>(m + 48);
    const uint32_t checksum_kind = load<uint32_t>(m + 56);
    if (file_bytes != size) {
      if (file_bytes > size) {
        throw Error(Status::bad_file, path + ": truncated: the header says the file has " + std::to_string(file_bytes) +
                                          " bytes, it has " + std::to_string(size) + " (copy it again)");
      }
      throw Error(Status::bad_file, path + ": the header says the file has " + std::to_string(file_bytes) + " bytes, it has " +
                                        std::to_string(size) + " (" + std::to_string(size - file_bytes) + " bytes appended?)");
    }
    if (header_bytes < m2dw::kHeaderBytes || header_bytes % 8 != 0 || header_bytes > size - m2dw::kTrailerBytes) {
      throw Error(Status::bad_file, path + ": header_bytes = " + std::to_string(header_bytes) +
                                        " (offset 0xc) is not a multiple of 8 within [64, file size - 16]");
    }
    if (data_offset % m2dw::kAlignment != 0 || data_offset < header_bytes || data_offset > size - m2dw::kTrailerBytes) {
      throw Error(Status::bad_file, path + ": data_offset = " + hex(data_offset) + " (offset 0x20) is not a multiple of 64 within [" +
                                        hex(header_bytes) + ", " + hex(size - m2dw::kTrailerBytes) + "]");
    }
    if (data_bytes != size - m2dw::kTrailerBytes - data_offset) {
      throw Error(Status::bad_file, path + ": data_bytes = " + std::to_string(data_bytes) + " (offset 0x28), expected " +
                                        std::to_string(size - m2dw::kTrailerBytes - data_offset) +
                                        " (file size - 16 - data_offset)");
    }
    if (checksum_kind != m2dw::kChecksumXXH64) {
      throw Error(Status::unsupported, path + ": checksum kind " + std::to_string(checksum_kind) +
                                           " (offset 0x38) is unknown; this build knows 1 (XXH64)");
    }
    if (metadata_count > m2dw::kMaxMetadataCount || tensor_count > m2dw::kMaxTensorCount) {
      throw Error(Status::bad_file, path + ": metadata_count = " + std::to_string(metadata_count) + ", tensor_count = " +
                                        std::to_string(tensor_count) + " (offsets 0x10, 0x18): the limits are " +
                                        std::to_string(m2dw::kMaxMetadataCount) + " and " + std::to_string(m2dw::kMaxTensorCount));
    }

    // ---- trailer and checksum ----
    const uint8_t* trailer = m + size - m2dw::kTrailerBytes;
    if (std::memcmp(trailer + 8, m2dw::kEndMagic, 8) != 0) {
      throw Error(Status::bad_file, path + ": end marker at offset " + hex(size - 8) + " is " +
                                        quoted(std::string(reinterpret_cast<const char*>(trailer + 8), 8)) +
                                        ", expected 'M2DW_END' (truncated and padded, or overwritten)");
    }
    w.checksum_ = load<uint64_t>(trailer);
    if (verify_now) {
      verify_checksum(w);
    } else {
      // Verified later (WeightFile::verify); a file the rest of the parse refuses is still
      // reported as damaged when its checksum says so, as when verified first.
      try {
        parse_body(w, header_bytes, metadata_count, tensor_count, data_offset, data_bytes);
      } catch (const Error&) {
        verify_checksum(w);
        throw;
      }
      return;
    }
    parse_body(w, header_bytes, metadata_count, tensor_count, data_offset, data_bytes);
  }

  static void verify_checksum(const WeightFile& w) {
    const uint64_t size = w.file_bytes_;
    const uint64_t computed = checksum_and_release(w, size_t(size - m2dw::kTrailerBytes));
    if (w.checksum_ != computed) {
      throw Error(Status::bad_file, w.path_ + ": checksum mismatch: the trailer says " + hex(w.checksum_) + ", the bytes [0, " +
                                        hex(size - m2dw::kTrailerBytes) + ") hash to " + hex(computed) +
                                        " (XXH64); the file is damaged, copy or export it again");
    }
  }

  static void parse_body(WeightFile& w, uint32_t header_bytes, uint64_t metadata_count, uint64_t tensor_count,
                         uint64_t data_offset, uint64_t data_bytes) {
    const std::string& path = w.path_;
    const uint8_t* m = w.map_;

    // ---- metadata ----
    Cursor c(path, m, header_bytes, data_offset);
    std::map<std::string, MetaValue> values;
    std::vector<std::string> order;
    for (uint64_t i = 0; i < metadata_count; ++i) {
      const std::string entry = "metadata entry " + std::to_string(i);
      const uint64_t at = c.pos();
      std::string key = c.string(m2dw::kMaxKeyBytes, entry + " key");
      if (!printable_name(key)) {
        throw Error(Status::bad_file, path + ": " + entry + " at offset " + hex(at) + ": key " + quoted(key) +
                                          " is empty or not printable ASCII");
      }
      const std::string what = entry + " '" + key + "'";
      const uint64_t type_at = c.pos();
      MetaValue v;
      v.type = meta_type(c.get<uint32_t>(what + " type"), false, path, what, type_at);
      if (v.type == MetaType::array) {
        const uint64_t elem_at = c.pos();
        v.elem_type = meta_type(c.get<uint32_t>(what + " element type"), true, path, what, elem_at);
        const uint64_t count_at = c.pos();
        const uint64_t count = c.get<uint64_t>(what + " element count");
        if (count > m2dw::kMaxArrayCount || count > c.left() / min_element_bytes(v.elem_type)) {
          throw Error(Status::bad_file, path + ": " + what + " at offset " + hex(count_at) + ": " + std::to_string(count) +
                                            " elements cannot fit in the " + std::to_string(c.left()) +
                                            " bytes left before the data section");
        }
        for (uint64_t j = 0; j < count; ++j) read_element(c, v.elem_type, v, path, what + " element " + std::to_string(j));
      } else {
        read_element(c, v.type, v, path, what + " value");
      }
      if (values.count(key)) {
        throw Error(Status::bad_file, path + ": " + entry + " at offset " + hex(at) + ": key '" + key + "' appears twice");
      }
      order.push_back(key);
      values.emplace(std::move(key), std::move(v));
    }
    MetaReader reader(path, values);
    w.config_ = parse_config(path, values, reader);
    for (const std::string& key : order) {
      if (!reader.taken(key)) w.extra_metadata_.push_back({key, values[key]});
    }

    // ---- directory ----
    const std::vector<TensorSpec> expected = expected_tensors(w.config_);
    std::map<std::string, const TensorSpec*> by_name;
    for (const TensorSpec& t : expected) by_name[t.name] = &t;
    std::map<std::string, size_t> seen;
    std::vector<uint64_t> entry_at;
    w.tensors_.reserve(size_t(std::min<uint64_t>(tensor_count, c.left() / 25)));  // 25: the smallest entry
    for (uint64_t i = 0; i < tensor_count; ++i) {
      const std::string entry = "tensor entry " + std::to_string(i);
      const uint64_t at = c.pos();
      TensorInfo t;
      t.name = c.string(m2dw::kMaxNameBytes, entry + " name");
      if (!printable_name(t.name)) {
        throw Error(Status::bad_file, path + ": " + entry + " at offset " + hex(at) + ": name " + quoted(t.name) +
                                          " is empty or not printable ASCII");
      }
      const std::string what = "tensor '" + t.name + "' (entry " + std::to_string(i) + ", offset " + hex(at) + ")";
      const uint32_t dtype = c.get<uint32_t>(what + " dtype");
      if (dtype > uint32_t(DType::i8)) {
        throw Error(Status::bad_file, path + ": " + what + ": dtype " + std::to_string(dtype) +
                                          " is unknown (0 f32, 1 f16, 2 bf16, 3 i8)");
      }
      if (dtype == uint32_t(DType::i8) && w.version_ < m2dw::kFirstInt8Version) {
        throw Error(Status::bad_file, path + ": " + what + ": dtype i8 in a version " + std::to_string(w.version_) +
                                          " file (i8 needs version 2)");
      }
      t.dtype = DType(dtype);
      const uint32_t rank = c.get<uint32_t>(what + " rank");
      if (rank > m2dw::kMaxRank) {
        throw Error(Status::bad_file, path + ": " + what + ": rank " + std::to_string(rank) + " exceeds " + std::to_string(m2dw::kMaxRank));
      }
      uint64_t numel = 1;
      for (uint32_t d = 0; d < rank; ++d) {
        const int64_t dim = c.get<int64_t>(what + " dimension " + std::to_string(d));
        if (dim < 0 || dim > m2dw::kMaxDim) {
          throw Error(Status::bad_file, path + ": " + what + ": dimension " + std::to_string(d) + " = " + std::to_string(dim) +
                                            " is not within [0, 2^31]");
        }
        t.shape.push_back(dim);
        numel = (numel > (uint64_t(1) << 62) / (uint64_t(dim) + 1)) ? (uint64_t(1) << 62) : numel * uint64_t(dim);
      }
      t.offset = c.get<uint64_t>(what + " offset");
      t.bytes = numel * dtype_bytes(t.dtype);
      if (t.offset % m2dw::kAlignment != 0) {
        throw Error(Status::bad_file, path + ": " + what + ": data offset " + hex(t.offset) + " is not a multiple of 64");
      }
      if (t.offset > data_bytes || t.bytes > data_bytes - t.offset) {
        throw Error(Status::bad_file, path + ": " + what + ": " + std::to_string(t.bytes) + " bytes at data offset " + hex(t.offset) +
                                          " end past the data section (" + std::to_string(data_bytes) + " bytes)");
      }
      if (seen.count(t.name)) {
        throw Error(Status::bad_file, path + ": " + what + ": the name appears twice (first as entry " +
                                          std::to_string(seen[t.name]) + ")");
      }
      seen[t.name] = size_t(i);
      entry_at.push_back(at);
      w.tensors_.push_back(std::move(t));
    }

    // The directory ends where the data section's padding starts, and the last tensor where
    // the data section's does: a count one too small leaves bytes nothing describes.
    if (m2dw::align_up(c.pos()) != data_offset) {
      throw Error(Status::bad_file, path + ": the directory ends at " + hex(c.pos()) + ", so the data section should start at " +
                                        hex(m2dw::align_up(c.pos())) + ", not " + hex(data_offset) +
                                        " (metadata_count or tensor_count damaged?)");
    }
    for (uint64_t p = c.pos(); p < data_offset; ++p) {
      if (m[p] != 0) {
        throw Error(Status::bad_file, path + ": padding byte at " + hex(p) + " before the data section is " + std::to_string(m[p]) +
                                          ", expected 0");
      }
    }
    uint64_t data_end = 0;
    for (const TensorInfo& t : w.tensors_) data_end = std::max(data_end, t.offset + t.bytes);
    if (m2dw::align_up(data_end) != data_bytes) {
      throw Error(Status::bad_file, path + ": the tensors end at data offset " + hex(data_end) + ", but the data section has " +
                                        std::to_string(data_bytes) + " bytes (a tensor entry lost? tensor_count damaged?)");
    }

    // ---- the tensors against the metadata ----
    for (size_t i = 0; i < w.tensors_.size(); ++i) {
      const TensorInfo& t = w.tensors_[i];
      const std::string what = "tensor '" + t.name + "' (entry " + std::to_string(i) + ", offset " + hex(entry_at[i]) + ")";
      std::vector<int64_t> want;
      if (t.name == m2dw::kTransitionName) {
        want = {w.config_.arch.num_classes, w.config_.arch.num_classes};
        if (t.dtype != DType::f32) {
          throw Error(Status::bad_file, path + ": " + what + ": dtype " + dtype_name(t.dtype) + ", expected f32");
        }
      } else if (!m2dw::int8_companion_layer(t.name).empty() && !by_name.count(t.name)) {
        continue;  // an int8 layer's scales: validate_int8 below
      } else {
        auto it = by_name.find(t.name);
        if (it == by_name.end()) {
          throw Error(Status::bad_file, path + ": " + what + " is not a tensor of the model m2d.arch.* describes (" +
                                            std::to_string(expected.size()) +
                                            " tensors; a decoder flag cleared without dropping its tensors? try m2d-convert strip-decoders)");
        }
        want = it->second->shape;
      }
      if (t.shape != want) {
        throw Error(Status::bad_file, path + ": " + what + ": shape " + shape_string(t.shape) + ", expected " +
                                          shape_string(want) + " from m2d.arch.*");
      }
    }
    size_t missing = 0;
    const TensorSpec* first_missing = nullptr;
    for (const TensorSpec& t : expected) {
      if (!seen.count(t.name)) {
        if (!first_missing) first_missing = &t;
        ++missing;
      }
    }
    if (first_missing) {
      throw Error(Status::bad_file, path + ": tensor '" + first_missing->name + "' is missing (expected shape " +
                                        shape_string(first_missing->shape) + " from m2d.arch.*); " + std::to_string(missing) +
                                        " of " + std::to_string(expected.size()) + " expected tensors are missing");
    }
    // no two tensors may share bytes
    std::vector<size_t> by_offset(w.tensors_.size());
    for (size_t i = 0; i < by_offset.size(); ++i) by_offset[i] = i;
    std::sort(by_offset.begin(), by_offset.end(),
              [&](size_t a, size_t b) { return w.tensors_[a].offset < w.tensors_[b].offset; });
    for (size_t j = 1; j < by_offset.size(); ++j) {
      const TensorInfo& prev = w.tensors_[by_offset[j - 1]];
      const TensorInfo& cur = w.tensors_[by_offset[j]];
      if (cur.offset < prev.offset + prev.bytes) {
        throw Error(Status::bad_file, path + ": tensor '" + cur.name + "' (data offset " + hex(cur.offset) + ") overlaps tensor '" +
                                          prev.name + "' (" + hex(prev.offset) + " + " + std::to_string(prev.bytes) + " bytes)");
      }
    }
    w.data_offset_ = data_offset;
    {
      std::vector<m2dw::TensorBytes> views;
      for (const TensorInfo& t : w.tensors_) views.push_back({&t.name, t.dtype, &t.shape, m + data_offset + t.offset});
      m2dw::validate_int8(views, path, Status::bad_file);
    }
    if (const TensorInfo* tr = w.find(m2dw::kTransitionName)) {
      m2dw::validate_transition(reinterpret_cast<const float*>(m + data_offset + tr->offset), w.config_.arch.num_classes, path,
                                Status::bad_file);
    }
  }
};

namespace {
const TensorInfo& require_tensor(const WeightFile& w, const std::string& name);
}  // namespace

std::shared_ptr<const WeightFile> WeightFile::open(const std::string& path) { return open(path, LoadMode::map); }

std::shared_ptr<const WeightFile> WeightFile::open(const std::string& path, LoadMode mode) {
  std::shared_ptr<WeightFile> w(new WeightFile());
  w->path_ = path;
  w->map_ = map_file(path, mode, w->file_bytes_);
  w->mapped_ = mode == LoadMode::map;
  Impl::parse(*w, true);
  w->release_all();
  return w;
}

std::shared_ptr<const WeightFile> WeightFile::open_unverified(const std::string& path) {
  std::shared_ptr<WeightFile> w(new WeightFile());
  w->path_ = path;
  w->map_ = map_file(path, LoadMode::map, w->file_bytes_);
  w->mapped_ = true;
  Impl::parse(*w, false);
  w->release_all();
  return w;
}

void WeightFile::verify() const { Impl::verify_checksum(*this); }

void WeightFile::release_range(uint64_t offset, uint64_t bytes) const {
  // Only a file mapping: MADV_DONTNEED on the anonymous copy would zero it.
  if (!mapped_ || bytes == 0 || offset >= file_bytes_) return;
  const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
  const uint64_t begin = offset / page * page, end = std::min(file_bytes_, offset + bytes);
  ::madvise(const_cast<uint8_t*>(map_) + begin, size_t(end - begin), MADV_DONTNEED);
}

void WeightFile::release(const std::string& name) const {
  if (const TensorInfo* t = find(name)) release_range(data_offset_ + t->offset, t->bytes);
}

void WeightFile::release_all() const { release_range(0, file_bytes_); }

const uint16_t* WeightFile::half_view(const std::string& name) const {
  const TensorInfo& t = require_tensor(*this, name);
  if (t.dtype != DType::f16 && t.dtype != DType::bf16) {
    throw Error(Status::bad_argument, path_ + ": tensor " + quoted(name) + " is stored as " + dtype_name(t.dtype) +
                                          "; half_view needs f16 or bf16 (use read_f32)");
  }
  return reinterpret_cast<const uint16_t*>(map_ + data_offset_ + t.offset);
}

WeightFile::~WeightFile() {
  if (map_) ::munmap(const_cast<uint8_t*>(map_), size_t(file_bytes_));
}

const TensorInfo* WeightFile::find(const std::string& name) const {
  for (const TensorInfo& t : tensors_) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

namespace {
const TensorInfo& require_tensor(const WeightFile& w, const std::string& name) {
  const TensorInfo* t = w.find(name);
  if (!t) throw Error(Status::bad_file, w.path() + ": no tensor " + quoted(name) + " in the file");
  return *t;
}
}  // namespace

std::vector<float> WeightFile::read_f32(const std::string& name) const {
  const TensorInfo& t = require_tensor(*this, name);
  const uint8_t* src = map_ + data_offset_ + t.offset;
  if (t.dtype == DType::f32) {
    // Constructed from the mapped floats (offsets are multiples of 64): one copy, no zero fill.
    const float* f = reinterpret_cast<const float*>(src);
    return std::vector<float>(f, f + t.numel());
  }
  std::vector<float> out(size_t(t.numel()));
  if (t.dtype == DType::i8) {  // dequantised: i8 x the output channel's scale (validated at open)
    const std::vector<float> scale = read_f32(name.substr(0, name.size() - 7) + kWeightScaleSuffix);
    const int64_t per = t.shape.empty() || t.shape[0] == 0 ? 1 : t.numel() / t.shape[0];
    for (size_t i = 0; i < out.size(); ++i) out[i] = float(int8_t(src[i])) * scale[i / size_t(per)];
    return out;
  }
  {
    float (*convert)(uint16_t) = t.dtype == DType::f16 ? f16_to_f32 : bf16_to_f32;
    for (size_t i = 0; i < out.size(); ++i) out[i] = convert(load<uint16_t>(src + 2 * i));
  }
  return out;
}

const float* WeightFile::f32_view(const std::string& name) const {
  const TensorInfo& t = require_tensor(*this, name);
  if (t.dtype != DType::f32) {
    throw Error(Status::bad_argument, path_ + ": tensor " + quoted(name) + " is stored as " + dtype_name(t.dtype) +
                                          "; f32_view needs f32 (use read_f32)");
  }
  return reinterpret_cast<const float*>(map_ + data_offset_ + t.offset);
}

}  // namespace m2d

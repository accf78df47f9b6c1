// The .m2dw writer: canonical tensor order (expected_tensors(), then "transition"), metadata in
// config_metadata() order then the extra entries, each tensor at a 64-byte boundary with zero
// padding, streamed through an AtomicFile with a running XXH64 for the trailer.
#include <xxhash.h>

#include <cstring>
#include <map>
#include <set>

#include "common/atomic_file.h"
#include "common/error.h"
#include "nets/weight_file.h"
#include "nets/weight_file_format.h"

namespace m2d {

using m2dw::quoted;
using m2dw::shape_string;

namespace {

int64_t checked_numel(const std::string& name, const std::vector<int64_t>& shape) {
  if (shape.size() > m2dw::kMaxRank) {
    throw Error(Status::bad_argument, "weight writer: tensor " + quoted(name) + ": rank " + std::to_string(shape.size()) +
                                          " exceeds " + std::to_string(m2dw::kMaxRank));
  }
  int64_t n = 1;
  for (int64_t d : shape) {
    if (d < 0 || d > m2dw::kMaxDim) {
      throw Error(Status::bad_argument, "weight writer: tensor " + quoted(name) + ": shape " + shape_string(shape) +
                                            " has a dimension outside [0, 2^31]");
    }
    n *= d;
    if (n > (int64_t(1) << 40)) throw Error(Status::bad_argument, "weight writer: tensor " + quoted(name) + " is too large");
  }
  return n;
}

class Sink {
 public:
  explicit Sink(const std::string& path) : file_(path), state_(XXH64_createState()) {
    if (!state_) throw Error(Status::out_of_memory, path + ": cannot allocate the checksum state");
    XXH64_reset(state_, 0);
  }
  ~Sink() { XXH64_freeState(state_); }
  void put(const void* p, size_t n) {
    file_.write(p, n);
    XXH64_update(state_, p, n);
    pos_ += n;
  }
  template <class T>
  void put(T v) {
    put(&v, sizeof v);
  }
  void str(const std::string& s) {
    put(uint64_t(s.size()));
    put(s.data(), s.size());
  }
  void pad_to(uint64_t target) {
    static const uint8_t zeros[64] = {};
    while (pos_ < target) put(zeros, size_t(std::min<uint64_t>(target - pos_, sizeof zeros)));
  }
  uint64_t pos() const { return pos_; }
  void finish() {
    const uint64_t sum = XXH64_digest(state_);
    file_.write(&sum, 8);
    file_.write(m2dw::kEndMagic, 8);
    file_.commit();
  }

 private:
  AtomicFile file_;
  XXH64_state_t* state_;
  uint64_t pos_ = 0;
};

uint64_t string_bytes(const std::string& s) { return 8 + s.size(); }

uint64_t value_bytes(const MetaValue& v, MetaType t, size_t count) {
  uint64_t n = 0;
  for (size_t i = 0; i < count; ++i) n += t == MetaType::boolean ? 1 : t == MetaType::string ? string_bytes(v.strings[i]) : 8;
  return n;
}

uint64_t entry_bytes(const MetaEntry& e) {
  const uint64_t n = string_bytes(e.key) + 4;
  if (e.value.type == MetaType::array) return n + 4 + 8 + value_bytes(e.value, e.value.elem_type, e.value.size());
  return n + value_bytes(e.value, e.value.type, 1);
}

void put_elements(Sink& s, const MetaValue& v, MetaType t, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    switch (t) {
      case MetaType::i64: s.put(int64_t(v.ints[i])); break;
      case MetaType::f64: s.put(double(v.floats[i])); break;
      case MetaType::boolean: s.put(uint8_t(v.ints[i] ? 1 : 0)); break;
      case MetaType::string: s.str(v.strings[i]); break;
      case MetaType::array: break;
    }
  }
}

void check_value(const MetaEntry& e) {
  const MetaValue& v = e.value;
  auto bad = [&](const std::string& why) { throw Error(Status::bad_argument, "weight writer: metadata key " + quoted(e.key) + ": " + why); };
  if (e.key.empty() || e.key.size() > m2dw::kMaxKeyBytes) bad("key length is not within [1, 256]");
  for (unsigned char c : e.key) {
    if (c <= 0x20 || c >= 0x7f) bad("key is not printable ASCII without spaces");
  }
  const MetaType t = v.type == MetaType::array ? v.elem_type : v.type;
  if (t == MetaType::array || uint32_t(v.type) > uint32_t(MetaType::array)) bad("arrays of arrays are not stored");
  const size_t count = v.type == MetaType::array ? v.size() : 1;
  const size_t have = t == MetaType::f64 ? v.floats.size() : t == MetaType::string ? v.strings.size() : v.ints.size();
  if (have < count || (v.type != MetaType::array && have != 1)) bad("the value holds no element of its type");
  if (count > m2dw::kMaxArrayCount) bad("more than 2^24 elements");
  for (const std::string& s : v.strings) {
    if (s.size() > m2dw::kMaxStringBytes) bad("a string longer than 1 MiB");
  }
}

}  // namespace

void WeightWriter::add(const std::string& name, const std::vector<int64_t>& shape, const float* data, DType dtype) {
  const int64_t n = checked_numel(name, shape);
  Pending p{name, shape, dtype, {}};
  p.bytes.resize(size_t(n) * dtype_bytes(dtype));
  if (dtype == DType::i8) {
    throw Error(Status::bad_argument, "weight writer: tensor " + quoted(name) + ": i8 tensors go through add_int8");
  } else if (dtype == DType::f32) {
    if (n) std::memcpy(p.bytes.data(), data, size_t(n) * 4);
  } else {
    uint16_t (*convert)(float) = dtype == DType::f16 ? f32_to_f16 : f32_to_bf16;
    for (int64_t i = 0; i < n; ++i) {
      const uint16_t h = convert(data[i]);
      std::memcpy(p.bytes.data() + 2 * i, &h, 2);
    }
  }
  for (Pending& q : tensors_) {
    if (q.name == name) {
      q = std::move(p);  // the last add of a name wins
      return;
    }
  }
  tensors_.push_back(std::move(p));
}

void WeightWriter::add_raw(const std::string& name, const std::vector<int64_t>& shape, DType dtype, const void* bytes) {
  if (uint32_t(dtype) > uint32_t(DType::i8)) throw Error(Status::bad_argument, "weight writer: tensor " + quoted(name) + ": unknown dtype");
  const int64_t n = checked_numel(name, shape);
  Pending p{name, shape, dtype, {}};
  p.bytes.resize(size_t(n) * dtype_bytes(dtype));
  if (!p.bytes.empty()) std::memcpy(p.bytes.data(), bytes, p.bytes.size());
  for (Pending& q : tensors_) {
    if (q.name == name) {
      q = std::move(p);
      return;
    }
  }
  tensors_.push_back(std::move(p));
}

void WeightWriter::add_metadata(MetaEntry entry) {
  for (const MetaEntry& e : config_metadata(config_)) {
    if (e.key == entry.key) {
      throw Error(Status::bad_argument, "weight writer: metadata key " + quoted(entry.key) +
                                            " comes from the ModelConfig; set it there, not as an extra entry");
    }
  }
  static const char* const kConfigKeys[] = {"m2d.model.dance_ids", "m2d.model.dance_names", "m2d.model.dance_beats"};
  for (const char* k : kConfigKeys) {
    if (entry.key == k) throw Error(Status::bad_argument, "weight writer: metadata key '" + entry.key + "' comes from the ModelConfig");
  }
  check_value(entry);
  for (MetaEntry& e : extra_metadata_) {
    if (e.key == entry.key) {
      e = std::move(entry);
      return;
    }
  }
  extra_metadata_.push_back(std::move(entry));
}

void WeightWriter::write(const std::string& path) const {
  m2dw::validate_config(config_, path, Status::bad_argument);
  const std::vector<TensorSpec> expected = expected_tensors(config_);
  std::map<std::string, const Pending*> by_name;
  for (const Pending& p : tensors_) by_name[p.name] = &p;
  std::vector<const Pending*> order;
  std::set<std::string> used;
  for (const TensorSpec& t : expected) {
    auto it = by_name.find(t.name);
    if (it == by_name.end()) {
      throw Error(Status::bad_argument, path + ": tensor '" + t.name + "' is missing (expected shape " + shape_string(t.shape) +
                                            " from m2d.arch.*)");
    }
    if (it->second->shape != t.shape) {
      throw Error(Status::bad_argument, path + ": tensor '" + t.name + "': shape " + shape_string(it->second->shape) +
                                            ", expected " + shape_string(t.shape) + " from m2d.arch.*");
    }
    order.push_back(it->second);
    used.insert(t.name);
  }
  if (auto it = by_name.find(m2dw::kTransitionName); it != by_name.end()) {
    const Pending& p = *it->second;
    const int64_t k = config_.arch.num_classes;
    if (p.shape != std::vector<int64_t>{k, k} || p.dtype != DType::f32) {
      throw Error(Status::bad_argument, path + ": tensor 'transition': " + dtype_name(p.dtype) + " " + shape_string(p.shape) +
                                            ", expected f32 [" + std::to_string(k) + "," + std::to_string(k) + "]");
    }
    m2dw::validate_transition(reinterpret_cast<const float*>(p.bytes.data()), k, path, Status::bad_argument);
    order.push_back(&p);
    used.insert(p.name);
  }
  bool any_int8 = false;
  for (const Pending& p : tensors_) {
    any_int8 = any_int8 || p.dtype == DType::i8;
    if (!used.count(p.name) && !m2dw::int8_companion_layer(p.name).empty()) {
      order.push_back(&p);  // checked by validate_int8 below
      used.insert(p.name);
    }
  }
  {
    std::vector<m2dw::TensorBytes> views;
    for (const Pending& p : tensors_) views.push_back({&p.name, p.dtype, &p.shape, p.bytes.data()});
    m2dw::validate_int8(views, path, Status::bad_argument);
  }
  for (const Pending& p : tensors_) {
    if (!used.count(p.name)) {
      throw Error(Status::bad_argument, path + ": tensor " + quoted(p.name) +
                                            " is not a tensor of the model m2d.arch.* describes (see docs/tensor_names.md)");
    }
    if (p.name.size() > m2dw::kMaxNameBytes) throw Error(Status::bad_argument, path + ": tensor name longer than 1024 bytes");
  }

  std::vector<MetaEntry> meta = config_metadata(config_);
  meta.insert(meta.end(), extra_metadata_.begin(), extra_metadata_.end());
  uint64_t dir_end = m2dw::kHeaderBytes;
  for (const MetaEntry& e : meta) dir_end += entry_bytes(e);
  std::vector<uint64_t> offsets;
  uint64_t data_bytes = 0;
  for (const Pending* p : order) {
    dir_end += string_bytes(p->name) + 4 + 4 + 8 * p->shape.size() + 8;
    offsets.push_back(data_bytes);
    data_bytes = m2dw::align_up(data_bytes + p->bytes.size());
  }
  const uint64_t data_offset = m2dw::align_up(dir_end);

  Sink s(path);
  s.put(m2dw::kMagic, 4);
  // Version 1 where it suffices, so that builds that read only version 1 still open fp32 files.
  s.put(uint32_t(any_int8 ? m2dw::kFirstInt8Version : 1));
  s.put(uint32_t(m2dw::kByteOrder));
  s.put(uint32_t(m2dw::kHeaderBytes));
  s.put(uint64_t(meta.size()));
  s.put(uint64_t(order.size()));
  s.put(uint64_t(data_offset));
  s.put(uint64_t(data_bytes));
  s.put(uint64_t(data_offset + data_bytes + m2dw::kTrailerBytes));
  s.put(uint32_t(m2dw::kChecksumXXH64));
  s.put(uint32_t(0));
  for (const MetaEntry& e : meta) {
    s.str(e.key);
    s.put(uint32_t(e.value.type));
    if (e.value.type == MetaType::array) {
      s.put(uint32_t(e.value.elem_type));
      s.put(uint64_t(e.value.size()));
      put_elements(s, e.value, e.value.elem_type, e.value.size());
    } else {
      put_elements(s, e.value, e.value.type, 1);
    }
  }
  for (size_t i = 0; i < order.size(); ++i) {
    const Pending& p = *order[i];
    s.str(p.name);
    s.put(uint32_t(p.dtype));
    s.put(uint32_t(p.shape.size()));
    for (int64_t d : p.shape) s.put(int64_t(d));
    s.put(uint64_t(offsets[i]));
  }
  s.pad_to(data_offset);
  for (size_t i = 0; i < order.size(); ++i) {
    s.pad_to(data_offset + offsets[i]);
    s.put(order[i]->bytes.data(), order[i]->bytes.size());
  }
  s.pad_to(data_offset + data_bytes);
  s.finish();
}

}  // namespace m2d

// oneDNN 2.x primitives for m2d's convolution layers (backends/onednn/onednn.h).
#include "backends/onednn/onednn.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <unordered_map>
#include <oneapi/dnnl/dnnl.hpp>

#include "common/error.h"

namespace m2d::onednn {

using dnnl::algorithm;
using dnnl::memory;
using tag = dnnl::memory::format_tag;

int ConvSpec::out_h() const {
  return transposed ? (h - 1) * stride - 2 * pad_y + kh : (h + 2 * pad_y - kh) / stride + 1;
}
int ConvSpec::out_w() const {
  return transposed ? (w - 1) * stride - 2 * pad_x + kw : (w + 2 * pad_x - kw) / stride + 1;
}

namespace {

// Everything that selects a primitive. The weights' address (with the layer's name) stands for
// the layer: a Model is immutable, its weight buffers neither move nor change while it and its
// Engine live (the contract of Session::conv).
struct Key {
  const float* weights;
  std::string name;
  std::array<int, 17> v;
  bool operator<(const Key& o) const {
    if (weights != o.weights) return weights < o.weights;
    if (v != o.v) return v < o.v;
    return name < o.name;
  }
};

Key make_key(const std::string& name, const ConvSpec& s, int n, int threads, const float* weights, bool int8 = false) {
  return Key{weights, name, {int(s.transposed), int(s.one_d), s.c_in, s.h, s.w, s.c_out, s.kh, s.kw, s.stride, s.pad_y,
                             s.pad_x, int(s.has_bias), int(s.has_residual), int(s.act), n, threads, int(int8)}};
}

struct Entry {
  dnnl::primitive prim;
  memory::desc src_md, dst_md, scratch_md;
  std::shared_ptr<memory> weights, bias;
  ResidualMode residual = ResidualMode::separate;
  size_t scratch_bytes = 0;
  std::string impl;
  // conv_int8 only: the quantising reorder of the fp32 NCHW src into the primitive's int8 layout,
  // the reorder of its fp32 dst back to NCHW (none when oneDNN keeps NCHW), their layouts, and
  // the bias divided by the output scales (oneDNN 2.x adds the bias before scaling).
  bool int8 = false;
  dnnl::reorder quantize_src, restore_dst;
  memory::desc q_src_md, conv_dst_md;
  bool dst_in_place = true;
  std::vector<float> bias_values;
};

memory::dims act_dims(const ConvSpec& s, int n, int c, int h, int w) {
  return s.one_d ? memory::dims{n, c, w} : memory::dims{n, c, h, w};
}

}  // namespace

struct Engine::Impl {
  ResidualMode residual = ResidualMode::separate;
  dnnl::engine eng{dnnl::engine::kind::cpu, 0};
  mutable std::mutex mu;
  std::map<Key, std::shared_ptr<const Entry>> cache;
  // Reordered weights per layer and chosen layout, shared by that layer's entries.
  std::multimap<std::pair<const float*, std::string>, std::pair<memory::desc, std::shared_ptr<memory>>> weights;
  size_t most_scratch = 0;
  std::map<std::string, std::string> impls;  // label -> implementation
};

Engine::Engine(ResidualMode residual) : impl_(std::make_unique<Impl>()) { impl_->residual = residual; }
Engine::~Engine() = default;

size_t Engine::scratchpad_bytes() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->most_scratch;
}

std::vector<std::string> Engine::implementations() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  std::vector<std::string> out;
  for (const auto& [label, impl] : impl_->impls) out.push_back(label + ": " + impl);
  return out;
}

struct Session::Impl {
  dnnl::stream stream;
  void* scratch = nullptr;
  size_t scratch_bytes = 0;
  std::vector<std::byte> own;  // when the caller's scratch is too small
  std::vector<std::byte> q_src, conv_dst;  // conv_int8's quantised src and its dst before the reorder
};

namespace {

dnnl::primitive_attr make_attr(const ConvSpec& s, const memory::desc& dst_md, ResidualMode mode) {
  dnnl::post_ops po;
  if (s.has_residual) {
    if (mode == ResidualMode::sum) po.append_sum(1.f);
    else if (mode == ResidualMode::binary) po.append_binary(algorithm::binary_add, dst_md);
  }
  if (s.has_residual && mode == ResidualMode::separate) {
    // bias only: the residual and the activation come in the pass after the primitive
  } else if (s.act == Activation::relu) po.append_eltwise(1.f, algorithm::eltwise_relu, 0.f, 0.f);
  else if (s.act == Activation::sigmoid) po.append_eltwise(1.f, algorithm::eltwise_logistic, 0.f, 0.f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(po);
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  return attr;
}

std::shared_ptr<const Entry> create(Engine::Impl& e, const std::string& name, const std::string& label,
                                    const ConvSpec& s, int n, const float* weights, const float* bias) {
  const int oh = s.out_h(), ow = s.out_w();
  if (n < 1 || s.c_in < 1 || s.c_out < 1 || s.w < 1 || s.h < 1 || oh < 1 || ow < 1 || s.stride < 1 ||
      (s.one_d && (s.h != 1 || s.kh != 1 || s.pad_y != 0)))
    throw Error(Status::bad_argument, "onednn: layer " + label + ": invalid geometry");
  const tag act_tag = s.one_d ? tag::ncw : tag::nchw;
  const memory::desc src_md(act_dims(s, n, s.c_in, s.h, s.w), memory::data_type::f32, act_tag);
  const memory::desc dst_md(act_dims(s, n, s.c_out, oh, ow), memory::data_type::f32, act_tag);
  // Logical weights dims are (out channels, in channels, spatial) for both kinds; the user's
  // buffer is OIHW for a conv, IOHW (PyTorch's transposed layout) for a deconv.
  const memory::dims wdims = s.one_d ? memory::dims{s.c_out, s.c_in, s.kw} : memory::dims{s.c_out, s.c_in, s.kh, s.kw};
  const tag user_wtag = s.transposed ? (s.one_d ? tag::bac : tag::iohw) : (s.one_d ? tag::oiw : tag::oihw);
  const memory::desc user_w_md(wdims, memory::data_type::f32, user_wtag);
  const memory::desc any_w_md(wdims, memory::data_type::f32, tag::any);
  const memory::desc bias_md = s.has_bias ? memory::desc({s.c_out}, memory::data_type::f32, tag::a) : memory::desc();
  const memory::dims strides = s.one_d ? memory::dims{s.stride} : memory::dims{s.stride, s.stride};
  const memory::dims pads = s.one_d ? memory::dims{s.pad_x} : memory::dims{s.pad_y, s.pad_x};

  auto entry = std::make_shared<Entry>();
  entry->src_md = src_md;
  entry->dst_md = dst_md;
  memory::desc chosen_w;
  try {
    // The engine's residual mode; a fused mode oneDNN refuses falls back to separate.
    for (ResidualMode mode : {e.residual, ResidualMode::separate}) try {
      const dnnl::primitive_attr attr = make_attr(s, dst_md, mode);
      if (s.transposed) {
        const dnnl::deconvolution_forward::desc d(dnnl::prop_kind::forward_inference, algorithm::deconvolution_direct,
                                                  src_md, any_w_md, bias_md, dst_md, strides, pads, pads);
        const dnnl::deconvolution_forward::primitive_desc pd(d, attr, e.eng);
        entry->prim = dnnl::deconvolution_forward(pd);
        chosen_w = pd.weights_desc();
        entry->scratch_md = pd.scratchpad_desc();
        entry->impl = pd.impl_info_str();
      } else {
        const dnnl::convolution_forward::desc d(dnnl::prop_kind::forward_inference, algorithm::convolution_direct,
                                                src_md, any_w_md, bias_md, dst_md, strides, pads, pads);
        const dnnl::convolution_forward::primitive_desc pd(d, attr, e.eng);
        entry->prim = dnnl::convolution_forward(pd);
        chosen_w = pd.weights_desc();
        entry->scratch_md = pd.scratchpad_desc();
        entry->impl = pd.impl_info_str();
      }
      entry->residual = mode;
      break;
    } catch (const dnnl::error&) {
      if (mode == ResidualMode::separate || !s.has_residual) throw;
    }
    entry->scratch_bytes = entry->scratch_md.get_size();
    // Weights reordered once per chosen layout. When oneDNN keeps the user's layout (its gemm
    // convolutions on NCHW do), the layer's own buffer is used in place: no second copy of the
    // weights, no reorder (the layer outlives the Engine's use of it: Session::conv's contract).
    for (auto [it, end] = e.weights.equal_range({weights, name}); it != end; ++it)
      if (it->second.first == chosen_w) entry->weights = it->second.second;
    if (!entry->weights) {
      memory user_w(user_w_md, e.eng, const_cast<float*>(weights));
      if (chosen_w == user_w_md) {
        entry->weights = std::make_shared<memory>(user_w);
      } else {
        dnnl::stream stream(e.eng);
        entry->weights = std::make_shared<memory>(chosen_w, e.eng);
        dnnl::reorder(user_w, *entry->weights).execute(stream, user_w, *entry->weights);
        stream.wait();
      }
      e.weights.emplace(std::make_pair(weights, name), std::make_pair(chosen_w, entry->weights));
    }
    if (s.has_bias) entry->bias = std::make_shared<memory>(bias_md, e.eng, const_cast<float*>(bias));
  } catch (const dnnl::error& err) {
    throw Error(Status::unsupported, "onednn: layer " + label + " (batch " + std::to_string(n) +
                                         "): oneDNN rejected it: " + err.what());
  }
  return entry;
}

// conv_int8's primitive: u8 (zero point 0) or s8 (128) src, s8 weights, fp32 dst, all in the
// layouts oneDNN picks.
std::shared_ptr<const Entry> create_int8(Engine::Impl& e, const std::string& label, const ConvSpec& s, int n,
                                         const float* weights, const float* bias, float input_scale,
                                         int input_zero_point) {
  const int oh = s.out_h(), ow = s.out_w();
  if (s.transposed || s.one_d || n < 1 || s.c_in < 1 || s.c_out < 1 || oh < 1 || ow < 1 || s.stride < 1)
    throw Error(Status::bad_argument, "onednn: layer " + label + ": int8 is for 2-D convolutions");
  if (!(input_scale > 0) || !std::isfinite(input_scale) || (input_zero_point != 0 && input_zero_point != 128))
    throw Error(Status::bad_argument, "onednn: layer " + label + ": invalid input scale or zero point");
  const memory::data_type src_type = input_zero_point == 0 ? memory::data_type::u8 : memory::data_type::s8;
  const memory::dims src_dims{n, s.c_in, s.h, s.w}, dst_dims{n, s.c_out, oh, ow};
  const memory::dims wdims{s.c_out, s.c_in, s.kh, s.kw};
  const int64_t per_channel = int64_t(s.c_in) * s.kh * s.kw;

  // Per output channel: the s8 weights and the scale that dequantises the accumulator.
  std::vector<int8_t> w8(size_t(s.c_out) * size_t(per_channel));
  std::vector<float> out_scale(size_t(s.c_out));
  auto entry = std::make_shared<Entry>();
  entry->int8 = true;
  for (int o = 0; o < s.c_out; ++o) {
    const float* w = weights + int64_t(o) * per_channel;
    float most = 0;
    for (int64_t i = 0; i < per_channel; ++i) most = std::max(most, std::fabs(w[i]));
    const float ws = most > 0 ? most / 127.f : 1.f;
    for (int64_t i = 0; i < per_channel; ++i)
      w8[size_t(o * per_channel + i)] = int8_t(std::lrint(std::clamp(w[i] / ws, -127.f, 127.f)));
    out_scale[size_t(o)] = input_scale * ws;
  }
  if (s.has_bias) {
    entry->bias_values.resize(size_t(s.c_out));
    for (int o = 0; o < s.c_out; ++o) entry->bias_values[size_t(o)] = bias[o] / out_scale[size_t(o)];
  }
  try {
    const memory::desc src_any(src_dims, src_type, tag::any);
    const memory::desc w_any(wdims, memory::data_type::s8, tag::any);
    const memory::desc dst_any(dst_dims, memory::data_type::f32, tag::any);
    const memory::desc bias_md = s.has_bias ? memory::desc({s.c_out}, memory::data_type::f32, tag::a) : memory::desc();
    dnnl::primitive_attr attr;
    attr.set_output_scales(1 << 1, out_scale);
    dnnl::post_ops po;
    if (!s.has_residual && s.act == Activation::relu) po.append_eltwise(1.f, algorithm::eltwise_relu, 0.f, 0.f);
    if (!s.has_residual && s.act == Activation::sigmoid) po.append_eltwise(1.f, algorithm::eltwise_logistic, 0.f, 0.f);
    attr.set_post_ops(po);
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
    const dnnl::convolution_forward::desc d(dnnl::prop_kind::forward_inference, algorithm::convolution_direct, src_any,
                                            w_any, bias_md, dst_any, {s.stride, s.stride}, {s.pad_y, s.pad_x},
                                            {s.pad_y, s.pad_x});
    const dnnl::convolution_forward::primitive_desc pd(d, attr, e.eng);
    entry->prim = dnnl::convolution_forward(pd);
    entry->scratch_md = pd.scratchpad_desc();
    entry->scratch_bytes = entry->scratch_md.get_size();
    entry->impl = pd.impl_info_str();
    entry->q_src_md = pd.src_desc();
    entry->conv_dst_md = pd.dst_desc();
    entry->src_md = memory::desc(src_dims, memory::data_type::f32, tag::nchw);
    entry->dst_md = memory::desc(dst_dims, memory::data_type::f32, tag::nchw);
    entry->dst_in_place = entry->conv_dst_md == entry->dst_md;

    dnnl::primitive_attr q_attr;
    q_attr.set_output_scales(0, {1.f / input_scale});
    entry->quantize_src = dnnl::reorder(dnnl::reorder::primitive_desc(e.eng, entry->src_md, e.eng, entry->q_src_md, q_attr));
    if (!entry->dst_in_place)
      entry->restore_dst = dnnl::reorder(dnnl::reorder::primitive_desc(e.eng, entry->conv_dst_md, e.eng, entry->dst_md));

    // The weights into the chosen layout (with the compensation it may carry), once.
    dnnl::stream stream(e.eng);
    memory user_w(memory::desc(wdims, memory::data_type::s8, tag::oihw), e.eng, w8.data());
    entry->weights = std::make_shared<memory>(pd.weights_desc(), e.eng);
    dnnl::reorder(user_w, *entry->weights).execute(stream, user_w, *entry->weights);
    stream.wait();
    if (s.has_bias) entry->bias = std::make_shared<memory>(bias_md, e.eng, entry->bias_values.data());
  } catch (const dnnl::error& err) {
    throw Error(Status::unsupported, "onednn: layer " + label + " (batch " + std::to_string(n) +
                                         ", int8): oneDNN rejected it: " + err.what());
  }
  return entry;
}

// The cached entry for `key`; on a miss, make() creates it under the engine's lock and
// implementations() lists it under `label` as describe(entry).
template <class Make, class Describe>
std::shared_ptr<const Entry> cached(Engine::Impl& e, const Key& key, const std::string& label, Make&& make,
                                    Describe&& describe) {
  std::lock_guard<std::mutex> lock(e.mu);
  auto it = e.cache.find(key);
  if (it != e.cache.end()) return it->second;
  std::shared_ptr<const Entry> entry = make();
  e.cache.emplace(key, entry);
  e.most_scratch = std::max(e.most_scratch, entry->scratch_bytes);
  e.impls[label] = describe(*entry);
  return entry;
}

// The scratchpad an entry runs with: the caller's memory when large enough, else the session's own.
void* scratch_for(Session::Impl& session, const Entry& entry) {
  if (entry.scratch_bytes <= session.scratch_bytes) return session.scratch;
  if (session.own.size() < entry.scratch_bytes) session.own.resize(entry.scratch_bytes);
  return session.own.data();
}

// dst = act(dst + residual), split across the run's threads.
void add_residual(float* dst, const float* residual, size_t count, Activation act, int threads) {
  const int64_t total = int64_t(count);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int64_t i = 0; i < total; ++i) {
    const float v = dst[i] + residual[i];
    dst[i] = act == Activation::relu ? (v > 0.f ? v : 0.f) : act == Activation::sigmoid ? 1.f / (1.f + std::exp(-v)) : v;
  }
}

}  // namespace

Session::Session(const Engine& engine, int threads, void* scratch, size_t scratch_bytes)
    : engine_(engine), threads_(std::max(threads, 1)), saved_threads_(omp_get_max_threads()),
      impl_(std::make_unique<Impl>()) {
  // oneDNN's OpenMP runtime runs every primitive on omp_get_max_threads() threads of the calling
  // thread: set for this thread only, restored by the destructor.
  omp_set_num_threads(threads_);
  impl_->stream = dnnl::stream(engine.impl_->eng);
  impl_->scratch = scratch;
  impl_->scratch_bytes = scratch ? scratch_bytes : 0;
}

Session::~Session() { omp_set_num_threads(saved_threads_); }

void Session::conv(const std::string& name, const ConvSpec& s, int n, const float* weights, const float* bias,
                   const float* src, const float* residual, float* dst) {
  Engine::Impl& e = *engine_.impl_;
  const std::string label = name + " bs" + std::to_string(n) + " t" + std::to_string(threads_);
  const std::shared_ptr<const Entry> entry = cached(
      e, make_key(name, s, n, threads_, weights), label, [&] { return create(e, name, label, s, n, weights, bias); },
      [&](const Entry& made) {
        const char* how[] = {" +residual pass", " +sum", " +binary_add"};
        return made.impl + (s.has_residual ? how[int(made.residual)] : "");
      });
  void* scratch = scratch_for(*impl_, *entry);
  try {
    memory src_m(entry->src_md, e.eng, const_cast<float*>(src));
    memory dst_m(entry->dst_md, e.eng, dst);
    std::unordered_map<int, memory> args{{DNNL_ARG_SRC, src_m}, {DNNL_ARG_WEIGHTS, *entry->weights}, {DNNL_ARG_DST, dst_m}};
    if (entry->scratch_bytes > 0) args.emplace(DNNL_ARG_SCRATCHPAD, memory(entry->scratch_md, e.eng, scratch));
    if (entry->bias) args.emplace(DNNL_ARG_BIAS, *entry->bias);
    if (s.has_residual && entry->residual == ResidualMode::sum && residual != dst)
      std::memcpy(dst, residual, entry->dst_md.get_size());
    if (s.has_residual && entry->residual == ResidualMode::binary)
      args.emplace(DNNL_ARG_ATTR_MULTIPLE_POST_OP(0) | DNNL_ARG_SRC_1,
                   memory(entry->dst_md, e.eng, const_cast<float*>(residual)));
    entry->prim.execute(impl_->stream, args);
    impl_->stream.wait();
    if (s.has_residual && entry->residual == ResidualMode::separate) add_residual(dst, residual, entry->dst_md.get_size() / sizeof(float), s.act, threads_);
  } catch (const dnnl::error& err) {
    throw Error(Status::internal, "onednn: layer " + name + " (batch " + std::to_string(n) + "): " + err.what());
  }
}

void Session::conv_int8(const std::string& name, const ConvSpec& s, int n, const float* weights, const float* bias,
                        float input_scale, int input_zero_point, const float* src, const float* residual, float* dst) {
  Engine::Impl& e = *engine_.impl_;
  const std::string label = name + " bs" + std::to_string(n) + " t" + std::to_string(threads_) + " int8";
  const std::shared_ptr<const Entry> entry = cached(
      e, make_key(name, s, n, threads_, weights, true), label,
      [&] { return create_int8(e, label, s, n, weights, bias, input_scale, input_zero_point); },
      [&](const Entry& made) {
        return made.impl + (made.dst_in_place ? "" : " +dst reorder") + (s.has_residual ? " +residual pass" : "");
      });
  void* scratch = scratch_for(*impl_, *entry);
  const auto grow = [](std::vector<std::byte>& v, size_t bytes) {
    if (v.size() < bytes) v.resize(bytes);
    return v.data();
  };
  try {
    memory src_m(entry->src_md, e.eng, const_cast<float*>(src));
    memory q_src(entry->q_src_md, e.eng, grow(impl_->q_src, entry->q_src_md.get_size()));
    entry->quantize_src.execute(impl_->stream, src_m, q_src);
    memory dst_m(entry->dst_md, e.eng, dst);
    memory conv_dst = entry->dst_in_place ? dst_m
                                          : memory(entry->conv_dst_md, e.eng, grow(impl_->conv_dst, entry->conv_dst_md.get_size()));
    std::unordered_map<int, memory> args{{DNNL_ARG_SRC, q_src}, {DNNL_ARG_WEIGHTS, *entry->weights}, {DNNL_ARG_DST, conv_dst}};
    if (entry->scratch_bytes > 0) args.emplace(DNNL_ARG_SCRATCHPAD, memory(entry->scratch_md, e.eng, scratch));
    if (entry->bias) args.emplace(DNNL_ARG_BIAS, *entry->bias);
    entry->prim.execute(impl_->stream, args);
    if (!entry->dst_in_place) entry->restore_dst.execute(impl_->stream, conv_dst, dst_m);
    impl_->stream.wait();
    if (s.has_residual) add_residual(dst, residual, entry->dst_md.get_size() / sizeof(float), s.act, threads_);
  } catch (const dnnl::error& err) {
    throw Error(Status::internal, "onednn: layer " + name + " (batch " + std::to_string(n) + ", int8): " + err.what());
  }
}

}  // namespace m2d::onednn

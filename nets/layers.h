// The graph's layers: a kernel family's shape (batch left open), the folded fp32 weights and the
// kernel chosen at plan time. Every layer calls its kernel through run(), the one place where a
// faster, packed variant can later replace the reference (swap `fn` and repack `weights` at plan
// time) without touching the graph's structure. Layers are immutable after the plan is built.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "kernels/conv1d/conv1d.h"
#include "kernels/conv2d/conv2d.h"
#include "kernels/conv_transpose1d/conv_transpose1d.h"
#include "kernels/conv_transpose2d/conv_transpose2d.h"
#include "kernels/eltwise/widen.h"
#include "kernels/linear/linear.h"
#include "kernels/winograd/winograd.h"
#include "kernels/maxpool2d/maxpool2d.h"
#include "kernels/mean/mean.h"
#include "nets/bn_fold.h"
#include "nets/exec.h"

namespace m2d {

// Reads a tensor by its canonical name (docs/tensor_names.md) as fp32, checking that its shape is
// `shape`; throws Error(bad_file) naming the source and the tensor otherwise.
using TensorReader = std::function<std::vector<float>(const std::string& name, const std::vector<int64_t>& shape)>;

// How the layers keep their weights (docs/decisions/004-weight-footprint.md).
struct WeightStorage {
  bool reference = true;  // keep `weights` (folded fp32, what the reference backend reads)
  bool fast = true;       // pack them for the fast backend (`packed`, or `half`)
  // A conv2d / linear weight stored as fp16 or bf16 stays 16-bit in the fast backend's packed
  // copy (`half`), unfolded, with the BatchNorm scale kept aside; run_fast widens it per call
  // into the context's weight scratch (bit-identical to widening and folding at load).
  bool half = true;
  // bf16: the E and P layers keep bf16 panels for the bf16 GEMM engine instead (folded weights
  // rounded once; `half` is not used). Applied only where precision_runs(bf16).
  Precision precision = Precision::fp32;
};

// A weight the source stores in int8 (weights_format.md, "int8 tensors"): s8 values in the
// tensor's shape, unfolded, the scale per output channel, the layer input's scale and zero point.
struct Int8Stored {
  std::vector<int8_t> values;
  std::vector<float> scale;
  float input_scale = 1;
  int input_zero_point = 0;
};

// Where the loaders get their tensors. stored_half, when set, tells which tensors the source
// stores as fp16/bf16 (read still returns them widened to fp32); stored_int8 which it stores in
// int8 (read returns them dequantised: values x scale).
struct TensorSource {
  TensorReader read;
  std::function<bool(const std::string& name, HalfType& type)> stored_half;
  WeightStorage storage;
  // When set, a loader hands back the fp32 weights it no longer needs (packed, the reference
  // copy not kept) so that `read` can fill the same memory for the next layer instead of
  // faulting in fresh pages for every layer.
  std::function<void(std::vector<float>&& spent)> recycle;
  std::function<bool(const std::string& name, Int8Stored& out)> stored_int8;
};

// A layer's int8 weights for the int8 kernels (kernels/gemm_int8/gemm_int8.h), BatchNorm folded
// into the per-channel scales: dequant[c] = input_scale * weight_scale[c] * bn_scale[c].
struct Int8Panels {
  std::vector<int8_t> packed;   // gemm_int8_pack / linear_int8_pack
  std::vector<int32_t> w_sum;   // [c_out]
  std::vector<float> dequant;   // [c_out]
  float input_inv_scale = 1;
  int input_zero_point = 0;
  bool empty() const { return packed.empty(); }
};
// Packs q (rows x k: a conv's [c_out][c_in*kh*kw] or a linear's [out][in]); bn_scale per row or
// empty. Throws Error(internal) naming `what` when q's sizes are not rows x k.
Int8Panels int8_panels(const std::string& what, int rows, int64_t k, const Int8Stored& q,
                       const std::vector<double>& bn_scale, bool linear);

BatchNormTensors read_batchnorm(const TensorReader& read, const std::string& prefix, int channels);

// A layer's weights packed in 16 bits as the GEMM engines lay them out ([blocks][rows][width],
// kernels/eltwise/widen.h), with the BatchNorm scale per packed channel (empty: none).
struct HalfPanels {
  WidenShape shape{};
  std::vector<uint16_t> bits;
  std::vector<double> scale;  // [blocks * width], 1 on padding channels
  bool empty() const { return bits.empty(); }
  // From panels packed in fp32 whose values are all `shape.type` values (throws Error(internal)
  // naming `what` otherwise); channels = the layer's real output channels.
  void assign(const std::string& what, const std::vector<float>& packed, const std::vector<double>& bn_scale);
  // Widens panels [b0, b1) into ctx.weights (panel b0 first), thread t's share of them, inside
  // the caller's parallel region; the caller puts a barrier (widen_barrier) before reading.
  // check() throws Error(internal) when ctx.weights cannot hold them.
  void check(const ExecContext& ctx, int64_t b0, int64_t b1) const;
  void widen_share(const ExecContext& ctx, const ThreadSplit& t, int64_t b0, int64_t b1) const;
};

// The barrier between widening and the GEMM inside one exec_parallel region (none for 1 thread).
inline void widen_barrier(const ThreadSplit& t) {
#if defined(_OPENMP)
  if (t.count > 1) {
#pragma omp barrier
  }
#else
  (void)t;
#endif
}

// An allocator whose resize leaves new elements uninitialised (value-initialisation skipped):
// for buffers that are written whole before they are read, such as packed weights, so that
// loading does not clear hundreds of megabytes only to overwrite them.
template <class T>
struct UninitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = UninitAllocator<U>;
  };
  UninitAllocator() = default;
  template <class U>
  UninitAllocator(const UninitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

struct Conv2dLayer {
  std::string name;     // the weight's tensor prefix, e.g. "encoder.stages.2.1.conv2"
  Conv2dShape shape{};  // shape.n is set per call
  std::vector<float> weights;  // layout of `fn`'s variant; the reference: [c_out][c_in][kh][kw]
  std::vector<float> bias;     // [c_out], BN folded in; empty for none
  Activation act = Activation::none;
  Conv2dFn fn = nullptr;
  // src [n][c_in][h][w], residual [n][c_out][oh][ow] or null, dst [n][c_out][oh][ow].
  // ctx: null runs `fn` (the reference); otherwise the fast backend (nets/fast_layers.cpp).
  void run(int n, const float* src, const float* residual, float* dst, const ExecContext* ctx = nullptr) const;
  // The fast backend's copy of the weights (conv2d_pack.h gemm8 layout), every element written
  // by the packing routine (resize leaves them uninitialised).
  std::vector<float, UninitAllocator<float>> packed;
  // packed holds a Winograd transform instead (kernels/winograd/winograd.h): F(4x4, 3x3) or
  // F(2x2, 3x3) as winograd_tile_for picks, for 3x3 s1 p1 layers on planes of 8x8 and more, fp32
  // weights, a CPU with AVX-512 at load.
  WinogradTile winograd = WinogradTile::none;
  // One input channel (the stem), fp32 weights: runs on the single-channel engine
  // (kernels/conv2d_mono/conv2d_mono.h, same gemm8 `packed`) when the run's ISA is AVX-512, on
  // the GEMM engine otherwise.
  bool mono = false;
  // The file stores this weight in 16 bits: the GEMM engine runs it whether its panels stay
  // 16-bit or are widened at load (WeightStorage::half), so both storages agree bit for bit.
  bool stored_16bit = false;
  HalfPanels half;            // instead of `packed` for a 16-bit weight (WeightStorage::half)
  // Precision::bf16: the folded weights for the bf16 GEMM engine (kernels/gemm_bf16/gemm_bf16.h),
  // instead of `packed` and `half`.
  std::vector<uint16_t> packed_bf16;
  // Precision::int8 and an int8 weight in the file: the int8 GEMM engine's panels, instead of all
  // of the above.
  Int8Panels int8;
  // The file's int8 quantisation of this layer's input (scale 0: none, or not loaded for int8),
  // kept also where m2d runs the layer in fp32: the oneDNN backend runs every such layer in int8.
  float file_int8_input_scale = 0;
  int file_int8_zero_point = 0;
  void pack_fast();
  void pack_bf16();
  void pack_int8(const Int8Stored& q, const std::vector<double>& bn_scale);
  // Packs the unfolded 16-bit-valued `weights` into `half` with the BatchNorm scale (or none).
  void pack_half(HalfType type, const std::vector<double>& bn_scale);
  void run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const;
  // This layer and the max-pool `pool` after it in one pass on the fast backend (the stem:
  // kernels/conv2d_mono/conv2d_mono.h), dst = the pooled output. false, having run nothing, where
  // that does not apply (not a mono layer, a run below AVX-512, oneDNN, another pool).
  bool run_fast_with_maxpool(int n, const float* src, const Maxpool2dShape& pool, float* dst, const ExecContext& ctx) const;
  size_t scratch_floats() const;  // per thread, fast backend
  // Weight scratch per run for a budget of `budget` floats: the layer is widened and run in chunks
  // of whole 8-channel panels that fit the budget (at least one panel), so a large layer does not
  // size the scratch. 0 for fp32 weights.
  size_t widen_floats(size_t budget) const;
  int64_t out_floats() const { return int64_t(shape.c_out) * shape.out_h() * shape.out_w(); }  // per sample
};

struct ConvTranspose2dLayer {
  std::string name;
  ConvTranspose2dShape shape{};
  std::vector<float> weights;  // reference: [c_in][c_out][k][k]
  std::vector<float> bias;     // [c_out] or empty
  Activation act = Activation::none;
  ConvTranspose2dFn fn = nullptr;
  void run(int n, const float* src, float* dst, const ExecContext* ctx = nullptr) const;
  std::vector<float> packed;       // the fast backend's weights (conv_transpose2d_pack.h phases, or linear panels for a 1x1 input)
  std::vector<float> packed_bias;  // bias per output feature where the fast path expands it
  // k3 s1 p1 on an 8x8+ plane, AVX-512 at load: packed is the Winograd transform of the equivalent
  // 3x3 convolution (kernels/winograd/winograd.h), as Conv2dLayer::winograd.
  WinogradTile winograd = WinogradTile::none;
  Conv2dShape winograd_shape() const { return {0, shape.c_in, shape.h, shape.w, shape.c_out, 3, 3, 1, 1}; }
  // k4 s2 p1 where winograd_deconv_applies, AVX-512 at load: packed is the F(3x3, 2x2) transform of
  // the four phases (kernels/winograd/winograd_deconv.h).
  bool winograd_s2 = false;
  void pack_fast();
  void run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const;
  size_t scratch_floats() const;
  int64_t out_floats() const { return int64_t(shape.c_out) * shape.out_h() * shape.out_w(); }
};

struct ConvTranspose1dLayer {
  std::string name;
  ConvTranspose1dShape shape{};
  std::vector<float> weights;  // reference: [c_in][c_out][k]
  std::vector<float> bias;
  Activation act = Activation::none;
  ConvTranspose1dFn fn = nullptr;
  void run(int n, const float* src, float* dst, const ExecContext* ctx = nullptr) const;
  std::vector<float> packed;       // the fast backend's weights (conv_transpose2d_pack.h phases)
  std::vector<float> packed_bias;  // bias per output feature where the fast path expands it
  void pack_fast();
  void run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const;
  size_t scratch_floats() const;
  int64_t out_floats() const { return int64_t(shape.c_out) * shape.out_w(); }
};

struct Conv1dLayer {
  std::string name;
  Conv1dShape shape{};
  std::vector<float> weights;  // reference: [c_out][c_in][k]
  std::vector<float> bias;
  Activation act = Activation::none;
  Conv1dFn fn = nullptr;
  void run(int n, const float* src, float* dst, const ExecContext* ctx = nullptr) const;
  std::vector<float> packed;       // the fast backend's weights (conv2d_pack.h gemm8 layout)
  std::vector<float> packed_bias;  // bias per output feature where the fast path expands it
  void pack_fast();
  void run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const;
  size_t scratch_floats() const;
  int64_t out_floats() const { return int64_t(shape.c_out) * shape.out_w(); }
};

struct LinearLayer {
  std::string name;
  LinearShape shape{};
  std::vector<float> weights;  // reference: [out][in]
  std::vector<float> bias;
  Activation act = Activation::none;
  LinearFn fn = nullptr;
  void run(int n, const float* src, const float* residual, float* dst, const ExecContext* ctx = nullptr) const;
  std::vector<float> packed;  // the fast backend's weights (linear_pack.h column panels)
  HalfPanels half;            // instead of `packed` for a 16-bit weight (WeightStorage::half)
  // Precision::bf16: the folded weights as bf16 column panels (kernels/linear_bf16/linear_bf16.h),
  // instead of `packed` and `half`.
  std::vector<uint16_t> packed_bf16;
  Int8Panels int8;  // as Conv2dLayer::int8 (kernels/gemm_int8/gemm_int8.h linear panels)
  void pack_fast();
  void pack_bf16();
  void pack_int8(const Int8Stored& q, const std::vector<double>& bn_scale);
  void pack_half(HalfType type, const std::vector<double>& bn_scale);
  void run_fast(int n, const float* src, const float* residual, float* dst, const ExecContext& ctx) const;
  size_t widen_floats() const { return size_t(half.shape.floats()); }
  size_t scratch_floats() const;  // per thread, fast backend (bf16 and int8; 0 for fp32)
};

struct Maxpool2dLayer {
  Maxpool2dShape shape{};  // shape.n is set per call
  Maxpool2dFn fn = maxpool2d_f32_nchw_ref;
  void run(int n, const float* src, float* dst, const ExecContext* ctx = nullptr) const;
  void run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const;
  int64_t out_floats() const { return int64_t(shape.c) * shape.out_h() * shape.out_w(); }
};

// The mean over the innermost axis of `rows_per_sample` rows of `len` per phrase.
struct MeanLayer {
  int64_t rows_per_sample = 0, len = 1;
  MeanFn fn = mean_f32_lastaxis_ref;
  void run(int n, const float* src, float* dst, const ExecContext* ctx = nullptr) const;
  void run_fast(int n, const float* src, float* dst, const ExecContext& ctx) const;
};

// Loaders: read "<name>.weight" (and "<name>.bias" when has_bias), fold the BatchNorm at
// `bn_prefix` when it is not empty, pick the kernel and keep the weights as src.storage says.
Conv2dLayer load_conv2d(const TensorSource& src, const std::string& name, const Conv2dShape& shape,
                        bool has_bias, const std::string& bn_prefix, Activation act);
ConvTranspose2dLayer load_conv_transpose2d(const TensorSource& src, const std::string& name,
                                           const ConvTranspose2dShape& shape, bool has_bias,
                                           const std::string& bn_prefix, Activation act);
ConvTranspose1dLayer load_conv_transpose1d(const TensorSource& src, const std::string& name,
                                           const ConvTranspose1dShape& shape, Activation act);
Conv1dLayer load_conv1d(const TensorSource& src, const std::string& name, const Conv1dShape& shape, Activation act);
LinearLayer load_linear(const TensorSource& src, const std::string& name, const LinearShape& shape,
                        const std::string& bn_prefix, Activation act);

}  // namespace m2d

// The whole reference graph: E, then D1, D2, D3 (where present and asked for) and P, on a batch of
// n phrases. A Model is immutable after construction (BN folded, kernels chosen) and safe to share
// between threads; each caller brings its own Workspace, sized by workspace_bytes(n).
//
//   auto file = WeightFile::open("model.m2dw");
//   Model model(file);
//   Workspace ws(model.workspace_bytes(n));
//   Outputs out;
//   model.run(x, n, out, RunOptions{}, ws);   // x: [n][1][128][128]
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/npy.h"
#include "nets/decoders.h"
#include "nets/encoder.h"
#include "nets/layers.h"
#include "nets/model_config.h"
#include "nets/predictor.h"

namespace m2d {

class WeightFile;

struct Tensor {
  std::vector<float> data;     // C order
  std::vector<int64_t> shape;  // empty when not computed
};

struct Outputs {
  Tensor logits;  // [n][K]
  Tensor u;       // [n][E]
  Tensor ft;      // [n][E][steps]
  Tensor mel;     // [n][1][128][128]   D1; empty when absent or not asked for
  Tensor melody;  // [n][1][128]        D2
  Tensor rhythm;  // [n][1][128]        D3 (sigmoid)
};

// The outputs by the names m2d-infer --input-tensor writes them under (<name>.npy) and
// m2d.Model.run returns them by; an empty Tensor is an output the model has not.
std::vector<std::pair<const char*, const Tensor*>> named_outputs(const Outputs& out);

// Checks an encoder input held as an NPY array (float32, or float64: converted) against the
// model's [N, 1, input_frames, input_bands] with 1 <= N <= 2^20 and every element finite, and
// returns it as float32. `name` starts every message. Throws Error(bad_argument).
std::vector<float> encoder_input(const NpyArray& x, const ArchConfig& arch, const std::string& name);

struct RunOptions {
  int threads = 1;       // OpenMP threads, >= 1; the batch is split between them, so results
                         // are the same for every thread count
  bool logits = true;    // run P
  bool mel = true;       // run D1 when the model has it
  bool melody = true;    // run D2 when the model has it
  bool rhythm = true;    // run D3 when the model has it
  // reference: the plain kernels, the batch split between threads. fast: packed weights and
  // SIMD engines (up to max_isa, capped by the CPU and M2D_MAX_ISA), every layer split between
  // the threads, so that batch 1 keeps them all busy (nets/exec.h). onednn: fast, with the
  // convolutions through oneDNN (builds with -DM2D_WITH_ONEDNN=ON; others throw unsupported).
  Backend backend = Backend::fast;
  Isa max_isa = Isa::avx512;
  // Fast backend, threads = 1 only (else Error(bad_argument)): called after each convolution and
  // linear layer of E and P (nets/exec.h). Not owned.
  LayerObserver* observer = nullptr;
};

// Scratch memory for one run at a time: 64-byte aligned floats. Not thread-safe; one per caller.
class Workspace {
 public:
  Workspace() = default;
  explicit Workspace(size_t bytes) { reserve(bytes); }
  void reserve(size_t bytes);  // grows only; growing discards the contents
  size_t bytes() const { return bytes_; }
  float* data() { return aligned_; }

 private:
  std::unique_ptr<float[]> storage_;  // uninitialised (new float[n], not a zero-filled vector)
  float* aligned_ = nullptr;
  size_t bytes_ = 0;
};

// What a Model loads from a file and how it keeps the weights (docs/decisions/004-weight-footprint.md).
struct LoadOptions {
  // Decoders to load when the file has them (E and P are always loaded). A decoder not loaded
  // is as absent: has_mel() is false and run() leaves its output empty.
  bool mel = true, melody = true, rhythm = true;
  // Default: both backends' copies, 16-bit weights kept 16-bit for the fast backend.
  WeightStorage storage;
  // 16-bit weights: the widening scratch's size in floats (at least P's largest layer; a larger
  // convolution is widened and run in chunks of output channels that fit). Tests lower it.
  size_t widen_budget = size_t(1) << 19;
  // E + P, the fast backend's copy only (one resident copy of the weights): what a
  // choreography needs. A reference run then builds the reference weights once, on first use.
  static LoadOptions deploy() {
    LoadOptions o;
    o.mel = o.melody = o.rhythm = false;
    o.storage.reference = false;
    return o;
  }
};

class Model {
 public:
  // Reads the tensors `options` asks for from the file (validated by WeightFile::open), folds
  // BN. A mapped file's pages are given back (WeightFile::release) as each tensor is copied.
  // With storage.reference false, the first run on Backend::reference builds a reference
  // twin from the file (thread-safe, once); with storage.fast false, a fast run throws.
  explicit Model(std::shared_ptr<const WeightFile> file, const LoadOptions& options = {});
  // From any tensor source (tests, converters); the reader names its source in messages.
  Model(const ArchConfig& arch, const TensorReader& read);
  // The same with load options (storage, precision; the decoder switches are honoured too).
  Model(const ArchConfig& arch, const TensorReader& read, const LoadOptions& options);

  const ArchConfig& arch() const { return arch_; }
  int num_classes() const { return predictor_.num_classes(); }
  int embed_dim() const { return encoder_.embed_dim(); }
  int steps() const { return encoder_.steps(); }
  bool has_mel() const { return mel_.has_value(); }
  bool has_melody() const { return melody_.has_value(); }
  bool has_rhythm() const { return rhythm_.has_value(); }
  const WeightFile* file() const { return file_.get(); }  // null when built from a reader
  // The networks alone, for benchmarks that time one of them (m2d-bench graph/D1).
  const Encoder& encoder() const { return encoder_; }
  const MelDecoder* mel_decoder() const { return mel_ ? &*mel_ : nullptr; }
  size_t scratch_floats() const { return scratch_floats_; }  // fast backend, per thread
  // The fast backend's widening scratch for 16-bit weights (one per run, the largest layer's);
  // 0 when every weight is kept in fp32.
  size_t widen_floats() const { return widen_floats_; }
  const LoadOptions& load_options() const { return options_; }
  // What the fast backend's E and P compute in: storage.precision where precision_runs() it,
  // else fp32 (a tool prints precision_fallback_message when that differs from what it asked).
  Precision precision() const {
    return options_.storage.precision != Precision::fp32 && precision_runs(options_.storage.precision)
               ? options_.storage.precision
               : Precision::fp32;
  }
  // Backend::onednn's engine and primitive cache (null in a build without oneDNN; nets/onednn_layers.h).
  const onednn::Engine* onednn_engine() const { return dnnl_.get(); }

  // Scratch a run of n phrases needs (any options, any thread count).
  size_t workspace_bytes(int n) const;
  // Same plus the fast backend's per-thread scratch; run() grows a smaller workspace to this.
  size_t workspace_bytes(int n, int threads) const;
  // x: [n][1][input_frames][input_bands] fp32. Fills `out` (resizing its tensors; a tensor not
  // computed is cleared). Throws Error(bad_argument) for n < 1, threads < 1, a null x or a
  // workspace smaller than workspace_bytes(n).
  void run(const float* x, int n, Outputs& out, const RunOptions& options, Workspace& ws) const;
  // Same, with a workspace of its own for this call.
  void run(const float* x, int n, Outputs& out, const RunOptions& options = {}) const;

 private:
  Model(std::shared_ptr<const WeightFile> file, const ArchConfig& arch, const TensorSource& src,
        const LoadOptions& options);
  const Model& reference_twin() const;
  void run_chunk(const float* x, int n, Outputs& out, const RunOptions& options, int64_t first, float* ws,
                 const ExecContext* ctx = nullptr) const;

  std::shared_ptr<const WeightFile> file_;
  ArchConfig arch_;
  Encoder encoder_;
  std::optional<MelDecoder> mel_;
  std::optional<SeqDecoder> melody_, rhythm_;
  Predictor predictor_;
  int64_t sample_floats_ = 0;  // workspace per phrase
  size_t scratch_floats_ = 0;  // fast backend, per thread, a multiple of 16
  size_t widen_floats_ = 0;    // fast backend, per run, a multiple of 16
  LoadOptions options_;
  struct Twin;                 // the reference weights built on demand (storage.reference off)
  std::shared_ptr<Twin> twin_;
  std::shared_ptr<onednn::Engine> dnnl_;  // Backend::onednn: primitives created on first use, per (layer, n, threads)
};

// Throws Error(bad_argument) naming the field when an architecture can't be built (SPEC §2 sizes).
void validate_arch(const ArchConfig& arch);

}  // namespace m2d

#include "nets/model.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

#include "common/error.h"
#include "nets/onednn_layers.h"

namespace m2d {

namespace {

constexpr size_t kAlign = 64;  // bytes: the widest vector register, and a cache line

void check(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "model architecture: " + what);
}

const ArchConfig& validated(const ArchConfig& arch) {
  validate_arch(arch);
  return arch;
}

}  // namespace

void validate_arch(const ArchConfig& a) {
  check(a.base_width >= 1, "base_width = " + std::to_string(a.base_width) + " is not >= 1");
  for (size_t s = 0; s < a.blocks.size(); ++s)
    check(a.blocks[s] >= 1, "blocks[" + std::to_string(s) + "] = " + std::to_string(a.blocks[s]) + " is not >= 1");
  check(a.expansion >= 1, "expansion = " + std::to_string(a.expansion) + " is not >= 1");
  // D1 halves the embedding three times, D2/D3 four times: embed_dim must split into 16.
  check(a.embed_dim >= 16 && a.embed_dim % 16 == 0,
        "embed_dim = " + std::to_string(a.embed_dim) + " is not a positive multiple of 16");
  check(a.predictor_hidden >= 1, "predictor_hidden = " + std::to_string(a.predictor_hidden) + " is not >= 1");
  check(a.se_width >= 1, "se_width = " + std::to_string(a.se_width) + " is not >= 1");
  check(a.resatt_blocks >= 0, "resatt_blocks = " + std::to_string(a.resatt_blocks) + " is negative");
  check(a.num_classes >= 1, "num_classes = " + std::to_string(a.num_classes) + " is not >= 1");
  // Five stride-2 steps (stem, pool, stages 2-4) leave input/32; D2/D3 and D1 rebuild 128.
  check(a.input_frames == 128, "input_frames = " + std::to_string(a.input_frames) + ", version 1 takes 128");
  check(a.input_bands >= 32 && a.input_bands % 32 == 0,
        "input_bands = " + std::to_string(a.input_bands) + " is not a positive multiple of 32");
}

void Workspace::reserve(size_t bytes) {
  if (bytes <= bytes_) return;
  // The old buffer goes first: growing never holds both (the contents are scratch, not kept).
  // Scratch: every float is written before it is read, so no zero fill (which would also fault
  // every page in at once, long before the graph touches it).
  storage_.reset();
  storage_.reset(new float[(bytes + kAlign) / sizeof(float) + 1]);
  const uintptr_t p = reinterpret_cast<uintptr_t>(storage_.get());
  aligned_ = reinterpret_cast<float*>((p + kAlign - 1) / kAlign * kAlign);
  bytes_ = bytes;
}

struct Model::Twin {
  std::once_flag once;
  std::unique_ptr<const Model> model;
};

Model::Model(const ArchConfig& arch, const TensorReader& read)
    : Model(nullptr, arch, TensorSource{read, nullptr, WeightStorage{}, nullptr, nullptr}, LoadOptions{}) {}

Model::Model(const ArchConfig& arch, const TensorReader& read, const LoadOptions& options)
    : Model(nullptr, arch, TensorSource{read, nullptr, options.storage, nullptr, nullptr}, options) {}

Model::Model(std::shared_ptr<const WeightFile> file, const ArchConfig& arch, const TensorSource& src,
             const LoadOptions& options)
    : file_(std::move(file)),
      arch_(validated(arch)),
      encoder_(arch_, src),
      predictor_(arch_, src),
      options_(options),
      twin_(std::make_shared<Twin>()) {
  if (!options_.storage.reference && !options_.storage.fast)
    throw Error(Status::bad_argument, "Model: LoadOptions keep neither the reference nor the fast weights");
  if (arch_.has_decoder_mel && options_.mel) mel_.emplace(arch_, src);
  if (arch_.has_decoder_melody && options_.melody)
    melody_.emplace(arch_, encoder_.steps(), "decoder_melody", Activation::none, src);
  if (arch_.has_decoder_rhythm && options_.rhythm)
    rhythm_.emplace(arch_, encoder_.steps(), "decoder_rhythm", Activation::sigmoid, src);
  // The linear layers widen whole (P's largest is hidden x E); a convolution larger than that
  // (or than LoadOptions::widen_budget) is widened and run in chunks of output channels.
  const size_t p_widen = predictor_.widen_floats();
  widen_floats_ = (std::max(encoder_.widen_floats(std::max(p_widen, options_.widen_budget)), p_widen) + 15) / 16 * 16;
  sample_floats_ = std::max(encoder_.workspace_floats(), predictor_.workspace_floats());
  if (mel_) sample_floats_ = std::max(sample_floats_, mel_->workspace_floats());
  if (melody_) sample_floats_ = std::max(sample_floats_, melody_->workspace_floats());
  if (rhythm_) sample_floats_ = std::max(sample_floats_, rhythm_->workspace_floats());
  scratch_floats_ = std::max(encoder_.scratch_floats(), predictor_.scratch_floats());
  if (mel_) scratch_floats_ = std::max(scratch_floats_, mel_->scratch_floats());
  if (melody_) scratch_floats_ = std::max(scratch_floats_, melody_->scratch_floats());
  if (rhythm_) scratch_floats_ = std::max(scratch_floats_, rhythm_->scratch_floats());
  scratch_floats_ = (scratch_floats_ + 15) / 16 * 16;
  dnnl_ = make_onednn_engine();
}

size_t Model::workspace_bytes(int n) const { return size_t(std::max(n, 0)) * size_t(sample_floats_) * sizeof(float); }

size_t Model::workspace_bytes(int n, int threads) const {
  return workspace_bytes(n) + (size_t(std::max(threads, 1)) * scratch_floats_ + widen_floats_) * sizeof(float);
}

const Model& Model::reference_twin() const {
  if (!file_)
    throw Error(Status::bad_argument, "model run: the reference backend needs reference weights, and this model "
                                      "has neither them nor a file to build them from");
  std::call_once(twin_->once, [&] {
    LoadOptions o = options_;
    o.storage.reference = true;
    o.storage.fast = false;
    twin_->model = std::make_unique<const Model>(file_, o);
  });
  return *twin_->model;
}

namespace {

void shape_tensor(Tensor& t, bool on, std::vector<int64_t> shape) {
  if (!on) {
    t.data.clear();
    t.shape.clear();
    return;
  }
  int64_t count = 1;
  for (int64_t d : shape) count *= d;
  t.data.resize(size_t(count));
  t.shape = std::move(shape);
}

float* at(Tensor& t, int64_t first) {
  if (t.shape.empty()) return nullptr;
  int64_t per = 1;
  for (size_t i = 1; i < t.shape.size(); ++i) per *= t.shape[i];
  return t.data.data() + first * per;
}

}  // namespace

void Model::run(const float* x, int n, Outputs& out, const RunOptions& opt) const {
  Workspace ws(workspace_bytes(n));
  run(x, n, out, opt, ws);
}

void Model::run(const float* x, int n, Outputs& out, const RunOptions& opt, Workspace& ws) const {
  if (n < 1) throw Error(Status::bad_argument, "model run: batch n = " + std::to_string(n) + " is not >= 1");
  if (!x) throw Error(Status::bad_argument, "model run: input is null");
  if (opt.threads < 1)
    throw Error(Status::bad_argument, "model run: threads = " + std::to_string(opt.threads) + " is not >= 1");
  if (ws.bytes() < workspace_bytes(n))
    throw Error(Status::bad_argument, "model run: workspace has " + std::to_string(ws.bytes()) +
                                          " bytes, a batch of " + std::to_string(n) + " needs " +
                                          std::to_string(workspace_bytes(n)) + " (Model::workspace_bytes)");
  if (opt.backend == Backend::reference && !options_.storage.reference) return reference_twin().run(x, n, out, opt, ws);
  if (opt.backend == Backend::onednn && !options_.storage.reference)
    throw Error(Status::bad_argument, "model run: Backend::onednn reads the fp32 weights, and this model was "
                                      "loaded without them (LoadOptions::storage.reference)");
  if (opt.observer && (opt.threads != 1 || opt.backend != Backend::fast))
    throw Error(Status::bad_argument, "model run: a layer observer needs the fast backend and threads = 1");
  if (opt.backend != Backend::reference && !options_.storage.fast)
    throw Error(Status::bad_argument, "model run: this model was loaded without the fast backend's weights "
                                      "(LoadOptions::storage.fast)");
  const int64_t e = embed_dim(), steps = encoder_.steps();
  shape_tensor(out.logits, opt.logits, {n, num_classes()});
  shape_tensor(out.u, true, {n, e});
  shape_tensor(out.ft, true, {n, e, steps});
  shape_tensor(out.mel, opt.mel && mel_, {n, 1, mel_ ? mel_->out_h() : 0, mel_ ? mel_->out_w() : 0});
  shape_tensor(out.melody, opt.melody && melody_, {n, 1, melody_ ? melody_->out_w() : 0});
  shape_tensor(out.rhythm, opt.rhythm && rhythm_, {n, 1, rhythm_ ? rhythm_->out_w() : 0});

  if (opt.backend == Backend::fast || opt.backend == Backend::onednn) {
    // Every layer splits its own work between the threads (batch 1 uses them all).
    // The per-thread scratch comes on top of workspace_bytes(n): a workspace sized by
    // workspace_bytes(n, threads) is used as is, a smaller one grows once here.
    // onednn: the primitives' scratchpad after that (its size known once they exist).
    const bool dnnl = opt.backend == Backend::onednn;
    if (dnnl && !dnnl_) throw Error(Status::unsupported, std::string("model run: ") + onednn_missing_message());
    const size_t fast_bytes = workspace_bytes(n, opt.threads), dnnl_bytes = dnnl ? onednn_scratchpad_bytes(dnnl_.get()) : 0;
    ws.reserve(fast_bytes + dnnl_bytes);
    const Isa isa = int(opt.max_isa) < int(best_isa()) ? opt.max_isa : best_isa();
    ExecContext ctx{opt.threads, isa, ws.data() + size_t(n) * size_t(sample_floats_), scratch_floats_};
    ctx.observer = opt.observer;
    if (widen_floats_) {  // after the per-thread scratch, inside workspace_bytes(n, threads)
      ctx.weights = ctx.scratch + size_t(opt.threads) * scratch_floats_;
      ctx.weights_floats = widen_floats_;
    }
    std::optional<OnednnRun> session;
    if (dnnl) session.emplace(dnnl_.get(), ctx, ws.data() + fast_bytes / sizeof(float), dnnl_bytes);
    // A large batch runs in chunks of kFastChunk phrases, one after another on the same slice of
    // the workspace: a chunk's activations (stage 0: 8 MB per tensor at 8 phrases) stay in L3,
    // a batch of 32's would not (graph/EP/bs32 ran ~3% slower per phrase than bs8). Results do
    // not depend on the batch, so chunking changes no bit.
    constexpr int kFastChunk = 8;
    const int64_t input_floats = int64_t(arch_.input_frames) * arch_.input_bands;
    for (int first = 0; first < n; first += kFastChunk)
      run_chunk(x + first * input_floats, std::min(kFastChunk, n - first), out, opt, first, ws.data(), &ctx);
    return;
  }
  // Each chunk of phrases runs the whole graph on its own slice of the workspace. Every kernel
  // computes a phrase the same way whatever the batch, so the split never changes a result.
  const int chunks = std::min(opt.threads, n);
  const int64_t input_floats = int64_t(arch_.input_frames) * arch_.input_bands;
  float* base = ws.data();
#if defined(_OPENMP)
#pragma omp parallel for num_threads(chunks) schedule(static)
#endif
  for (int c = 0; c < chunks; ++c) {
    const int64_t first = int64_t(n) * c / chunks, last = int64_t(n) * (c + 1) / chunks;
    run_chunk(x + first * input_floats, int(last - first), out, opt, first, base + first * sample_floats_);
  }
}

void Model::run_chunk(const float* x, int n, Outputs& out, const RunOptions& opt, int64_t first, float* ws,
                      const ExecContext* ctx) const {
  float* ft = at(out.ft, first);
  float* u = at(out.u, first);
  float* logits = at(out.logits, first);
  // E and P in one team region (nets/exec.h exec_team) where the encoder would open one for itself:
  // the predictor's ~16 layers then cost a team barrier each instead of a fork/join (graph/EP/bs1).
  // The decoders (outputs of their own, the same whatever the order) run after it.
  if (opens_team(ctx)) {
    exec_team(*ctx, [&](const ExecContext& team) {
      encoder_.run(n, x, ft, u, ws, &team);
      if (logits) predictor_.run(n, u, logits, ws, &team);
    });
  } else {
    encoder_.run(n, x, ft, u, ws, ctx);
    if (logits) predictor_.run(n, u, logits, ws, ctx);
  }
  if (float* dst = at(out.mel, first)) mel_->run(n, u, dst, ws, ctx);
  if (float* dst = at(out.melody, first)) melody_->run(n, ft, dst, ws, ctx);
  if (float* dst = at(out.rhythm, first)) rhythm_->run(n, ft, dst, ws, ctx);
}

std::vector<std::pair<const char*, const Tensor*>> named_outputs(const Outputs& out) {
  return {{"logits", &out.logits}, {"u", &out.u},         {"ft", &out.ft},
          {"mel", &out.mel},       {"melody", &out.melody}, {"rhythm", &out.rhythm}};
}

std::vector<float> encoder_input(const NpyArray& x, const ArchConfig& arch, const std::string& name) {
  if (x.dtype != NpyDtype::f32 && x.dtype != NpyDtype::f64)
    throw Error(Status::bad_argument, name + ": input tensor must be float32 (or float64)");
  auto shape_text = [](const std::vector<int64_t>& shape) {
    std::string s = "[";
    for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
    return s + "]";
  };
  if (x.shape.size() != 4 || x.shape[0] < 1 || x.shape[1] != 1 || x.shape[2] != arch.input_frames || x.shape[3] != arch.input_bands)
    throw Error(Status::bad_argument, name + ": shape " + shape_text(x.shape) + ", expected [N,1," +
                                          std::to_string(arch.input_frames) + "," + std::to_string(arch.input_bands) +
                                          "] with N >= 1 (the model's m2d.arch.input_frames/bands)");
  if (x.shape[0] > (int64_t(1) << 20))
    throw Error(Status::bad_argument, name + ": batch of " + std::to_string(x.shape[0]) + " is too large");
  std::vector<float> src = x.to_float();
  for (size_t i = 0; i < src.size(); ++i)
    if (!std::isfinite(src[i]))
      throw Error(Status::bad_argument, name + ": element " + std::to_string(i) +
                                            " is not finite (NaN or Inf); the graph would only propagate it");
  return src;
}

}  // namespace m2d

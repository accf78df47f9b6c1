// The hooks between the graph's convolution layers and the oneDNN backend (backends/onednn,
// -DM2D_WITH_ONEDNN=ON). This header and nets/onednn_layers.cpp compile in every build: without
// the option the hooks never fire (ctx.dnnl stays null) and asking for the backend throws
// Error(unsupported) saying how to build it.
#pragma once

#include <cstddef>
#include <memory>

#include "nets/exec.h"
#include "nets/layers.h"

namespace m2d {

// True when this build has the oneDNN backend.
bool onednn_compiled();
// What a build without it says when asked for it.
const char* onednn_missing_message();
// The engine (and primitive cache) a Model owns; null in a build without oneDNN.
std::shared_ptr<onednn::Engine> make_onednn_engine();
// The largest scratchpad the engine's primitives need so far (0 for null).
size_t onednn_scratchpad_bytes(const onednn::Engine* engine);

// One run's oneDNN session; ctx.dnnl points to it while it lives. Throws Error(unsupported) in a
// build without oneDNN (or with a null engine).
class OnednnRun {
 public:
  OnednnRun(const onednn::Engine* engine, ExecContext& ctx, void* scratch, size_t scratch_bytes);
  ~OnednnRun();
  OnednnRun(const OnednnRun&) = delete;
  OnednnRun& operator=(const OnednnRun&) = delete;

 private:
  std::unique_ptr<onednn::Session> session_;
};

// The dispatch hooks (one line in each layer family's run_fast): run the layer through oneDNN
// and return true when the context carries a oneDNN session, else return false.
bool onednn_run_conv2d(const ExecContext& ctx, const Conv2dLayer& l, int n, const float* src, const float* residual, float* dst);
bool onednn_run_conv1d(const ExecContext& ctx, const Conv1dLayer& l, int n, const float* src, float* dst);
bool onednn_run_deconv2d(const ExecContext& ctx, const ConvTranspose2dLayer& l, int n, const float* src, float* dst);
bool onednn_run_deconv1d(const ExecContext& ctx, const ConvTranspose1dLayer& l, int n, const float* src, float* dst);

inline bool onednn_run(const ExecContext& ctx, const Conv2dLayer& l, int n, const float* src, const float* residual, float* dst) {
  return ctx.dnnl && onednn_run_conv2d(ctx, l, n, src, residual, dst);
}
inline bool onednn_run(const ExecContext& ctx, const Conv1dLayer& l, int n, const float* src, float* dst) {
  return ctx.dnnl && onednn_run_conv1d(ctx, l, n, src, dst);
}
inline bool onednn_run(const ExecContext& ctx, const ConvTranspose2dLayer& l, int n, const float* src, float* dst) {
  return ctx.dnnl && onednn_run_deconv2d(ctx, l, n, src, dst);
}
inline bool onednn_run(const ExecContext& ctx, const ConvTranspose1dLayer& l, int n, const float* src, float* dst) {
  return ctx.dnnl && onednn_run_deconv1d(ctx, l, n, src, dst);
}

}  // namespace m2d

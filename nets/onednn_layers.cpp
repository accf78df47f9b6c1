// nets/onednn_layers.h: layer geometry -> backends/onednn specs, and the stubs of a build
// without oneDNN.
#include "nets/onednn_layers.h"

#include "common/error.h"

#if defined(M2D_WITH_ONEDNN) && M2D_WITH_ONEDNN
#include "backends/onednn/onednn.h"
#define M2D_ONEDNN_ON 1
#else
#define M2D_ONEDNN_ON 0
#endif

namespace m2d {

#if M2D_ONEDNN_ON

bool onednn_compiled() { return true; }
std::shared_ptr<onednn::Engine> make_onednn_engine() { return std::make_shared<onednn::Engine>(); }
size_t onednn_scratchpad_bytes(const onednn::Engine* engine) { return engine ? engine->scratchpad_bytes() : 0; }

OnednnRun::OnednnRun(const onednn::Engine* engine, ExecContext& ctx, void* scratch, size_t scratch_bytes) {
  if (!engine) throw Error(Status::internal, "model run: backend onednn: the model has no oneDNN engine");
  session_ = std::make_unique<onednn::Session>(*engine, ctx.threads, scratch, scratch_bytes);
  ctx.dnnl = session_.get();
}
OnednnRun::~OnednnRun() = default;

namespace {
const float* or_null(const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); }

// oneDNN reorders the layer's fp32 reference weights (once, into the layout it picks).
template <class Layer>
const float* fp32_weights(const Layer& l) {
  if (l.weights.empty())
    throw Error(Status::unsupported, "onednn: layer " + l.name +
                                         ": its fp32 weights were not kept at load (WeightStorage::reference = false)");
  return l.weights.data();
}
}  // namespace

bool onednn_run_conv2d(const ExecContext& ctx, const Conv2dLayer& l, int n, const float* src, const float* residual,
                       float* dst) {
  const Conv2dShape& s = l.shape;
  onednn::ConvSpec c;
  c.c_in = s.c_in, c.h = s.h, c.w = s.w, c.c_out = s.c_out, c.kh = s.kh, c.kw = s.kw, c.stride = s.stride;
  c.pad_y = c.pad_x = s.pad;
  c.has_bias = !l.bias.empty(), c.has_residual = residual != nullptr, c.act = l.act;
  if (l.file_int8_input_scale > 0)  // an int8 layer of an int8 model (also one m2d runs in fp32): oneDNN's int8
    ctx.dnnl->conv_int8(l.name, c, n, fp32_weights(l), or_null(l.bias), l.file_int8_input_scale,
                        l.file_int8_zero_point, src, residual, dst);
  else
    ctx.dnnl->conv(l.name, c, n, fp32_weights(l), or_null(l.bias), src, residual, dst);
  return true;
}

bool onednn_run_conv1d(const ExecContext& ctx, const Conv1dLayer& l, int n, const float* src, float* dst) {
  const Conv1dShape& s = l.shape;
  onednn::ConvSpec c;
  c.one_d = true;
  c.c_in = s.c_in, c.w = s.w, c.c_out = s.c_out, c.kw = s.k, c.stride = s.stride, c.pad_x = s.pad;
  c.has_bias = !l.bias.empty(), c.act = l.act;
  ctx.dnnl->conv(l.name, c, n, fp32_weights(l), or_null(l.bias), src, nullptr, dst);
  return true;
}

bool onednn_run_deconv2d(const ExecContext& ctx, const ConvTranspose2dLayer& l, int n, const float* src, float* dst) {
  const ConvTranspose2dShape& s = l.shape;
  onednn::ConvSpec c;
  c.transposed = true;
  c.c_in = s.c_in, c.h = s.h, c.w = s.w, c.c_out = s.c_out, c.kh = c.kw = s.k, c.stride = s.stride;
  c.pad_y = c.pad_x = s.pad;
  c.has_bias = !l.bias.empty(), c.act = l.act;
  ctx.dnnl->conv(l.name, c, n, fp32_weights(l), or_null(l.bias), src, nullptr, dst);
  return true;
}

bool onednn_run_deconv1d(const ExecContext& ctx, const ConvTranspose1dLayer& l, int n, const float* src, float* dst) {
  const ConvTranspose1dShape& s = l.shape;
  onednn::ConvSpec c;
  c.transposed = c.one_d = true;
  c.c_in = s.c_in, c.w = s.w, c.c_out = s.c_out, c.kw = s.k, c.stride = s.stride, c.pad_x = s.pad;
  c.has_bias = !l.bias.empty(), c.act = l.act;
  ctx.dnnl->conv(l.name, c, n, fp32_weights(l), or_null(l.bias), src, nullptr, dst);
  return true;
}

#else  // a build without oneDNN

namespace onednn {
class Session {};
}  // namespace onednn

bool onednn_compiled() { return false; }
std::shared_ptr<onednn::Engine> make_onednn_engine() { return nullptr; }
size_t onednn_scratchpad_bytes(const onednn::Engine*) { return 0; }

OnednnRun::OnednnRun(const onednn::Engine*, ExecContext&, void*, size_t) {
  throw Error(Status::unsupported, onednn_missing_message());
}
OnednnRun::~OnednnRun() = default;

bool onednn_run_conv2d(const ExecContext&, const Conv2dLayer&, int, const float*, const float*, float*) { return false; }
bool onednn_run_conv1d(const ExecContext&, const Conv1dLayer&, int, const float*, float*) { return false; }
bool onednn_run_deconv2d(const ExecContext&, const ConvTranspose2dLayer&, int, const float*, float*) { return false; }
bool onednn_run_deconv1d(const ExecContext&, const ConvTranspose1dLayer&, int, const float*, float*) { return false; }

#endif

}  // namespace m2d

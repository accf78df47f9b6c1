// The C API (include/m2d.h) over the engine: nothing but statuses and caller-owned messages
// cross the boundary (STYLE.md §5). Every entry point runs its body inside guarded(), which
// turns m2d::Error, bad_alloc and any other exception into a status and a message.
#include "m2d.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "audio/analysis.h"
#include "common/error.h"
#include "common/version.h"
#include "dance/choreography.h"
#include "dance/pipeline.h"
#include "nets/model.h"

struct m2d_model {
  std::unique_ptr<m2d::Pipeline> pipeline;
  std::string identity_json;  // m2d_model_identity_json
};

struct m2d_context {
  const m2d_model* model = nullptr;
  m2d_context_options options{};
  m2d::Workspace workspace;  // sized at create for options.max_batch phrases; reused by every call
};

struct m2d_result {
  std::string json;
  int phrases = 0;
  double tempo = 0;
};

namespace {

m2d_status to_c(m2d::Status s) {
  switch (s) {
    case m2d::Status::ok: return M2D_STATUS_OK;
    case m2d::Status::bad_argument: return M2D_STATUS_BAD_ARGUMENT;
    case m2d::Status::bad_file: return M2D_STATUS_BAD_FILE;
    case m2d::Status::io_error: return M2D_STATUS_IO_ERROR;
    case m2d::Status::unsupported: return M2D_STATUS_UNSUPPORTED;
    case m2d::Status::out_of_memory: return M2D_STATUS_OUT_OF_MEMORY;
    case m2d::Status::internal: return M2D_STATUS_INTERNAL;
  }
  return M2D_STATUS_INTERNAL;
}

m2d_status report(m2d_error* err, m2d_status status, const char* message) {
  if (err) {
    err->status = status;
    std::snprintf(err->message, sizeof err->message, "%s", message);
  }
  return status;
}

template <class Body>
m2d_status guarded(m2d_error* err, Body&& body) noexcept {
  try {
    body();
    if (err) {
      err->status = M2D_STATUS_OK;
      err->message[0] = '\0';
    }
    return M2D_STATUS_OK;
  } catch (const m2d::Error& e) {
    return report(err, to_c(e.status()), e.what());
  } catch (const std::bad_alloc&) {
    return report(err, M2D_STATUS_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& e) {
    return report(err, M2D_STATUS_INTERNAL, e.what());
  } catch (...) {
    return report(err, M2D_STATUS_INTERNAL, "unknown failure");
  }
}

void require(bool ok, const char* what) {
  if (!ok) throw m2d::Error(m2d::Status::bad_argument, what);
}

int default_threads() {
  // Physical cores are what the kernels scale with; hardware_concurrency counts SMT siblings,
  // so halve it when it is even and above 2 (a common 2-way SMT layout).
  unsigned hc = std::thread::hardware_concurrency();
  if (hc == 0) return 1;
  if (hc > 2 && hc % 2 == 0) hc /= 2;
  return static_cast<int>(hc);
}

m2d_context_options resolved(const m2d_context_options* options) {
  m2d_context_options o;
  m2d_context_options_default(&o);
  if (options) o = *options;
  require(o.threads >= 0 && o.threads <= 1024, "m2d_context_options.threads must be within [0, 1024]");
  require(o.max_batch >= 1 && o.max_batch <= 1024, "m2d_context_options.max_batch must be within [1, 1024]");
  require(o.top_k >= 1, "m2d_context_options.top_k must be >= 1");
  require(o.lambda >= 0 && o.lambda == o.lambda, "m2d_context_options.lambda must be >= 0");
  require(o.beats == M2D_BEATS_M2D || o.beats == M2D_BEATS_LIBROSA,
          "m2d_context_options.beats must be M2D_BEATS_M2D (0) or M2D_BEATS_LIBROSA (1)");
  if (o.threads == 0) o.threads = default_threads();
  return o;
}

m2d::ChoreographRequest request_for(const m2d_context& c) {
  m2d::ChoreographRequest r;
  r.threads = c.options.threads;
  r.max_batch = c.options.max_batch;
  r.decode.top_k = c.options.top_k;
  r.decode.lambda = c.options.lambda;
  r.decode.forbid_repeats = c.options.no_repeat != 0;
  r.decode.validate();
  return r;
}

m2d::BeatTracker tracker_for(const m2d_context& c) {
  return c.options.beats == M2D_BEATS_LIBROSA ? m2d::BeatTracker::librosa : m2d::BeatTracker::m2d;
}

void finish(const m2d::Choreography& ch, m2d_result** out) {
  auto r = std::make_unique<m2d_result>();
  r->json = m2d::choreography_to_json(ch);
  r->phrases = static_cast<int>(ch.phrases.size());
  r->tempo = ch.tempo;
  *out = r.release();
}

}  // namespace

extern "C" {

const char* m2d_version(void) { return m2d::version_string(); }

m2d_status m2d_model_open(const char* weights_path, const char* library_dir, m2d_model** out, m2d_error* err) {
  return m2d_model_open_precision(weights_path, library_dir, M2D_PRECISION_FP32, out, err);
}

m2d_precision m2d_model_precision(const m2d_model* model) {
  if (!model) return M2D_PRECISION_FP32;
  switch (model->pipeline->model().precision()) {
    case m2d::Precision::bf16: return M2D_PRECISION_BF16;
    case m2d::Precision::int8: return M2D_PRECISION_INT8;
    default: return M2D_PRECISION_FP32;
  }
}

m2d_status m2d_model_open_precision(const char* weights_path, const char* library_dir, m2d_precision precision,
                                    m2d_model** out, m2d_error* err) {
  return guarded(err, [&] {
    require(weights_path && library_dir && out, "m2d_model_open: weights_path, library_dir and out must not be NULL");
    // A C caller may pass any int: read it as one (loading an out-of-range value through the
    // enum type is undefined behaviour in C++).
    int value = 0;
    static_assert(sizeof value == sizeof precision, "m2d_precision is an int-sized enum");
    std::memcpy(&value, &precision, sizeof value);
    require(value == M2D_PRECISION_FP32 || value == M2D_PRECISION_BF16 || value == M2D_PRECISION_INT8,
            ("m2d_model_open_precision: precision " + std::to_string(value) +
             " is not M2D_PRECISION_FP32 (0), M2D_PRECISION_BF16 (1) or M2D_PRECISION_INT8 (2)")
                .c_str());
    *out = nullptr;
    m2d::PipelineOptions po;
    po.model_path = weights_path;
    po.library_dir = library_dir;
    po.precision = precision == M2D_PRECISION_BF16   ? m2d::Precision::bf16
                   : precision == M2D_PRECISION_INT8 ? m2d::Precision::int8
                                                     : m2d::Precision::fp32;
    auto m = std::make_unique<m2d_model>();
    m->pipeline = std::make_unique<m2d::Pipeline>(po);
    nlohmann::json identity;
    for (const auto& [key, ref] : {std::make_pair("model", m->pipeline->model_ref()),
                                   std::make_pair("library", m->pipeline->library_ref())})
      identity[key] = {{"id", ref.id}, {"file", ref.file}, {"checksum", ref.checksum}};
    m->identity_json = identity.dump();
    *out = m.release();
  });
}

void m2d_model_close(m2d_model* model) { delete model; }

int m2d_model_num_classes(const m2d_model* model) { return model ? model->pipeline->num_classes() : 0; }
const char* m2d_model_identity_json(const m2d_model* model) { return model ? model->identity_json.c_str() : ""; }

void m2d_context_options_default(m2d_context_options* options) {
  if (!options) return;
  options->threads = 0;
  options->max_batch = 8;
  options->top_k = 5;
  options->lambda = 1.f;
  options->no_repeat = 0;
  options->beats = M2D_BEATS_M2D;
}

size_t m2d_context_workspace_bytes(const m2d_model* model, const m2d_context_options* options) {
  if (!model) return 0;
  try {
    return model->pipeline->workspace_bytes(resolved(options).max_batch);
  } catch (...) {
    return 0;
  }
}

m2d_status m2d_context_create(const m2d_model* model, const m2d_context_options* options, m2d_context** out,
                              m2d_error* err) {
  return guarded(err, [&] {
    require(model && out, "m2d_context_create: model and out must not be NULL");
    *out = nullptr;
    auto c = std::make_unique<m2d_context>();
    c->model = model;
    c->options = resolved(options);
    request_for(*c);  // validates the decoding options now, not at the first song
    c->workspace.reserve(model->pipeline->workspace_bytes(c->options.max_batch));
    *out = c.release();
  });
}

void m2d_context_free(m2d_context* context) { delete context; }

m2d_status m2d_context_choreograph_file(m2d_context* context, const char* audio_path, m2d_result** out,
                                        m2d_error* err) {
  return guarded(err, [&] {
    require(context && audio_path && out, "m2d_context_choreograph_file: context, audio_path and out must not be NULL");
    *out = nullptr;
    const m2d::Pipeline& p = *context->model->pipeline;
    const m2d::ChoreographRequest req = request_for(*context);
    const m2d::AnalysisResult a = m2d::analyze_file(audio_path, p.analysis_config(req.threads, tracker_for(*context)));
    finish(p.choreograph(a, audio_path, req, context->workspace), out);
  });
}

m2d_status m2d_context_choreograph_memory(m2d_context* context, const void* data, size_t bytes, const char* name,
                                          m2d_result** out, m2d_error* err) {
  return guarded(err, [&] {
    require(context && data && out, "m2d_context_choreograph_memory: context, data and out must not be NULL");
    require(bytes > 0, "m2d_context_choreograph_memory: the buffer is empty");
    *out = nullptr;
    const std::string song = name && *name ? name : "memory";
    const m2d::Pipeline& p = *context->model->pipeline;
    const m2d::ChoreographRequest req = request_for(*context);
    const m2d::AnalysisResult a = m2d::analyze_memory(song, data, bytes, p.analysis_config(req.threads, tracker_for(*context)));
    finish(p.choreograph(a, song, req, context->workspace), out);
  });
}

const char* m2d_result_json(const m2d_result* result) { return result ? result->json.c_str() : ""; }
int m2d_result_num_phrases(const m2d_result* result) { return result ? result->phrases : 0; }
double m2d_result_tempo(const m2d_result* result) { return result ? result->tempo : 0.0; }
void m2d_result_free(m2d_result* result) { delete result; }

m2d_status m2d_context_infer(m2d_context* context, const float* x, int n, float* logits, float* u, m2d_error* err) {
  return guarded(err, [&] {
    require(context && x, "m2d_context_infer: context and x must not be NULL");
    require(n >= 1 && n <= context->options.max_batch, "m2d_context_infer: n must be within [1, max_batch]");
    const m2d::Model& model = context->model->pipeline->model();
    m2d::RunOptions ro;
    ro.threads = context->options.threads;
    ro.mel = ro.melody = ro.rhythm = false;
    m2d::Outputs outputs;
    model.run(x, n, outputs, ro, context->workspace);
    if (logits) std::copy(outputs.logits.data.begin(), outputs.logits.data.end(), logits);
    if (u) std::copy(outputs.u.data.begin(), outputs.u.data.end(), u);
  });
}

}  // extern "C"

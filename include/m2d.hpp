// m2d.hpp — a thin C++ RAII wrapper over the C API in m2d.h. Header-only; failures become
// m2d::api_error carrying the status and the library's message. Nothing here touches the
// engine's internals: an embedder can use it with only the installed library.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "m2d.h"

// Namespace m2d::api, so that it never collides with the engine's own m2d:: types.
namespace m2d {
namespace api {

class api_error : public std::runtime_error {
 public:
  api_error(m2d_status status, const std::string& message) : std::runtime_error(message), status_(status) {}
  m2d_status status() const { return status_; }

 private:
  m2d_status status_;
};

namespace detail {
inline void check(m2d_status status, const m2d_error& err) {
  if (status != M2D_STATUS_OK) throw api_error(status, err.message);
}
}  // namespace detail

// A choreography for one song.
class Result {
 public:
  explicit Result(m2d_result* r) : r_(r, &m2d_result_free) {}
  std::string json() const { return m2d_result_json(r_.get()); }
  int num_phrases() const { return m2d_result_num_phrases(r_.get()); }
  double tempo() const { return m2d_result_tempo(r_.get()); }

 private:
  std::unique_ptr<m2d_result, void (*)(m2d_result*)> r_;
};

// An opened model: share one between threads (hold it in a shared_ptr), give each thread a Context.
class Model {
 public:
  explicit Model(const std::string& weights_path, const std::string& library_dir = "",
                 m2d_precision precision = M2D_PRECISION_FP32)
      : m_(nullptr, &m2d_model_close) {
    m2d_error err{};
    m2d_model* raw = nullptr;
    detail::check(m2d_model_open_precision(weights_path.c_str(), library_dir.empty() ? nullptr : library_dir.c_str(),
                                           precision, &raw, &err),
                  err);
    m_.reset(raw);
  }
  m2d_precision precision() const { return m2d_model_precision(m_.get()); }
  int num_classes() const { return m2d_model_num_classes(m_.get()); }
  const m2d_model* get() const { return m_.get(); }

 private:
  std::unique_ptr<m2d_model, void (*)(m2d_model*)> m_;
};

// Per-thread state: a preallocated workspace and options. Not thread-safe; one per thread.
class Context {
 public:
  explicit Context(const Model& model, const m2d_context_options* options = nullptr) : c_(nullptr, &m2d_context_free) {
    m2d_error err{};
    m2d_context* raw = nullptr;
    detail::check(m2d_context_create(model.get(), options, &raw, &err), err);
    c_.reset(raw);
  }
  Result choreograph_file(const std::string& audio_path) {
    m2d_error err{};
    m2d_result* r = nullptr;
    detail::check(m2d_context_choreograph_file(c_.get(), audio_path.c_str(), &r, &err), err);
    return Result(r);
  }
  Result choreograph_memory(const void* data, size_t bytes, const std::string& name) {
    m2d_error err{};
    m2d_result* r = nullptr;
    detail::check(m2d_context_choreograph_memory(c_.get(), data, bytes, name.c_str(), &r, &err), err);
    return Result(r);
  }

 private:
  std::unique_ptr<m2d_context, void (*)(m2d_context*)> c_;
};

}  // namespace api
}  // namespace m2d
